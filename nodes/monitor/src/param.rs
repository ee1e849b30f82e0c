//! `aeris-topic param list|get`: a node's parameters through its parameter services, printed as
//! `ros2 param list|get` prints them.

use aeris_ros::param_client::ParameterClient;
use aeris_ros::ros2_client::ParameterValue;
use aeris_ros::RosNode;
use anyhow::{bail, Result};
use std::time::Duration;

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(subcommand)]
    action: Action,
    /// How long to wait for the node's parameter services.
    #[arg(long, default_value_t = 10.0, global = true)]
    wait_s: f64,
}

#[derive(clap::Subcommand, Debug)]
enum Action {
    /// The names of NODE's parameters (e.g. `/world`, `/uav0/actor`).
    List { node: String },
    /// The value of NODE's parameter NAME.
    Get { node: String, name: String },
}

/// Calls NODE's `list_parameters` or `get_parameters` service.
pub fn run(node: &mut RosNode, args: Args) -> Result<()> {
    let (action, wait) = (args.action, Duration::from_secs_f64(args.wait_s));
    let target = match &action {
        Action::List { node } | Action::Get { node, .. } => node.clone(),
    };
    let client = ParameterClient::new(&mut node.node, &target).map_err(|e| anyhow::anyhow!("`{target}`: {e}"))?;
    let spinner = node.spinner()?;
    let executor = smol::Executor::new();
    executor.spawn(spinner).detach();
    smol::block_on(executor.run(async {
        if !client.wait_for_services(&node.node, wait).await {
            bail!("node `{target}` answers no list_parameters service within {wait:?} (is it running?)");
        }
        match action {
            Action::List { .. } => {
                let mut names = client.names(wait).await?;
                names.sort();
                for n in names {
                    out!("  {n}");
                }
            }
            Action::Get { name: parameter, .. } => {
                let values = client.values(vec![parameter.clone()], wait).await?;
                let Some(value) = values.into_iter().next() else {
                    bail!("{target} returned no value for `{parameter}`")
                };
                let line = ros2_param_get_line(&value).ok_or_else(|| {
                    anyhow::anyhow!("parameter `{parameter}` of {target} is not set (or not declared)")
                })?;
                out!("{line}");
            }
        }
        Ok(())
    }))
}

/// The line `ros2 param get` prints for `value` (`None`: not set). ros2 prints the rclpy value with
/// Python's `print`: `True`/`False`, floats as Python's shortest `repr` (`10.0`, `1e-05`, `1e+16`), and
/// the numeric arrays as `array.array`s.
fn ros2_param_get_line(value: &ParameterValue) -> Option<String> {
    let floats = |v: &[f64]| v.iter().map(|&d| python_float(d)).collect::<Vec<_>>().join(", ");
    let list = |items: Vec<String>| format!("[{}]", items.join(", "));
    Some(match value {
        ParameterValue::NotSet => return None,
        ParameterValue::Boolean(b) => format!("Boolean value is: {}", python_bool(*b)),
        ParameterValue::Integer(i) => format!("Integer value is: {i}"),
        ParameterValue::Double(d) => format!("Double value is: {}", python_float(*d)),
        ParameterValue::String(s) => format!("String value is: {s}"),
        ParameterValue::ByteArray(v) => {
            format!("Byte values are: {}", list(v.iter().map(|b| format!("b'\\x{b:02x}'")).collect()))
        }
        ParameterValue::BooleanArray(v) => {
            format!("Boolean values are: {}", list(v.iter().map(|&b| python_bool(b).to_string()).collect()))
        }
        ParameterValue::IntegerArray(v) => {
            format!("Integer values are: array('q', {})", list(v.iter().map(i64::to_string).collect()))
        }
        ParameterValue::DoubleArray(v) => format!("Double values are: array('d', [{}])", floats(v)),
        ParameterValue::StringArray(v) => {
            format!(
                "String values are: {}",
                list(v.iter().map(|s| format!("'{}'", s.replace('\\', "\\\\").replace('\'', "\\'"))).collect())
            )
        }
    })
}

fn python_bool(b: bool) -> &'static str {
    if b {
        "True"
    } else {
        "False"
    }
}

/// Python's `repr` of a float: the shortest digits that read back as `d` (as Rust's), in positional
/// notation with at least one decimal when the decimal exponent is in -4..16, else as `1.5e+16`, `1e-05`.
fn python_float(d: f64) -> String {
    if d.is_nan() {
        return "nan".into();
    }
    if d.is_infinite() {
        return if d > 0.0 { "inf".into() } else { "-inf".into() };
    }
    let scientific = format!("{d:e}");
    let (mantissa, exponent) = scientific.split_once('e').expect("`{:e}` has an exponent");
    let exponent: i32 = exponent.parse().expect("`{:e}`'s exponent is an integer");
    if d == 0.0 || (-4..16).contains(&exponent) {
        // Rust's Debug is positional in this range, with `.0` on whole numbers, as Python's repr.
        return format!("{d:?}");
    }
    let sign = if exponent < 0 { '-' } else { '+' };
    format!("{mantissa}e{sign}{:02}", exponent.abs())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each expected line is what Python 3 prints for the value (`repr` of the float, `print` of the
    /// bool and of the arrays), which is what `ros2 param get` shows.
    #[test]
    fn param_get_prints_values_as_ros2_param_get_does() {
        let floats = [
            (10.0, "10.0"),
            (0.1, "0.1"),
            (1e-05, "1e-05"),
            (0.0001, "0.0001"),
            (1e16, "1e+16"),
            (1e15, "1000000000000000.0"),
            (123456789.125, "123456789.125"),
            (-2.5e-7, "-2.5e-07"),
            (1.5e300, "1.5e+300"),
            (f64::INFINITY, "inf"),
            (f64::NEG_INFINITY, "-inf"),
            (f64::NAN, "nan"),
            (0.0, "0.0"),
            (-0.0, "-0.0"),
            (2f64.powi(60), "1.152921504606847e+18"),
            (5e-324, "5e-324"),
        ];
        for (value, python) in floats {
            let line = ros2_param_get_line(&ParameterValue::Double(value)).unwrap();
            assert_eq!(line, format!("Double value is: {python}"), "{value:e}");
        }
        let line = |v| ros2_param_get_line(&v).unwrap();
        assert_eq!(line(ParameterValue::Boolean(true)), "Boolean value is: True");
        assert_eq!(line(ParameterValue::Integer(10)), "Integer value is: 10");
        assert_eq!(line(ParameterValue::String("road".into())), "String value is: road");
        assert_eq!(line(ParameterValue::DoubleArray(vec![1.0, 0.5])), "Double values are: array('d', [1.0, 0.5])");
        assert_eq!(line(ParameterValue::IntegerArray(vec![1, 2])), "Integer values are: array('q', [1, 2])");
        assert_eq!(line(ParameterValue::BooleanArray(vec![true, false])), "Boolean values are: [True, False]");
        assert_eq!(line(ParameterValue::StringArray(vec!["a".into(), "b".into()])), "String values are: ['a', 'b']");
        assert_eq!(ros2_param_get_line(&ParameterValue::NotSet), None);
    }
}
