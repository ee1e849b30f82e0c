//! ROS 2 parameters mapped onto a node's config struct: defaults < `--params-file` sections (`/**`, then
//! `/ns/**`, then the bare node name, then the fully qualified name) < `-p name:=value` < the program's own
//! flags. Dotted names (`world.num_uavs`) are nested keys, as in ROS 2 parameter YAML.

use crate::args::RosArgs;
use serde::de::DeserializeOwned;
use serde_yaml::{Mapping, Value};
use std::path::Path;

#[derive(Debug, thiserror::Error)]
pub enum ParamsError {
    #[error("cannot read params file {path}: {source}")]
    Read {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("params file {path} is not ROS 2 parameter YAML: {reason}")]
    Format { path: String, reason: String },
    #[error("parameter `{path}`: {reason}")]
    Invalid { path: String, reason: String },
}

/// Sets `name` (dotted for nesting) to `value` in `tree`.
pub fn set_param(tree: &mut Value, name: &str, value: Value) {
    let mut node = tree;
    let mut parts = name.split('.').peekable();
    while let Some(part) = parts.next() {
        if !node.is_mapping() {
            *node = Value::Mapping(Mapping::new());
        }
        let map = node.as_mapping_mut().expect("made a mapping above");
        if parts.peek().is_none() {
            map.insert(Value::from(part), value);
            return;
        }
        node = map.entry(Value::from(part)).or_insert_with(|| Value::Mapping(Mapping::new()));
    }
}

pub use aeris_overlay::merge;

/// The `ros__parameters` that a params file gives the node `fqn` (e.g. `/uav0/actor`).
pub fn params_from_file(path: &Path, fqn: &str) -> Result<Value, ParamsError> {
    let text = std::fs::read_to_string(path)
        .map_err(|source| ParamsError::Read { path: path.display().to_string(), source })?;
    let doc: Value = serde_yaml::from_str(&text)
        .map_err(|e| ParamsError::Format { path: path.display().to_string(), reason: e.to_string() })?;
    let format_err = |reason: String| ParamsError::Format { path: path.display().to_string(), reason };
    let Value::Mapping(sections) = doc else {
        return if doc.is_null() {
            Ok(Value::Mapping(Mapping::new()))
        } else {
            Err(format_err("top level must be a mapping of node names".into()))
        };
    };
    let (namespace, base_name) = fqn.rsplit_once('/').unwrap_or(("", fqn));
    let specificity = |key: &str| -> Option<u8> {
        match key {
            "/**" | "**" => Some(0),
            k if k
                .strip_suffix("/**")
                .is_some_and(|ns| !ns.is_empty() && (namespace == ns || namespace.starts_with(&format!("{ns}/")))) =>
            {
                Some(1)
            }
            k if k == base_name => Some(2),
            k if k == fqn || k.trim_start_matches('/') == fqn.trim_start_matches('/') => Some(3),
            _ => None,
        }
    };
    let mut matching: Vec<(u8, Value)> = Vec::new();
    for (key, section) in sections {
        let key = key.as_str().ok_or_else(|| format_err("node names must be strings".into()))?.to_string();
        let Some(rank) = specificity(&key) else { continue };
        let params = match section {
            Value::Mapping(mut m) => m.remove("ros__parameters").unwrap_or(Value::Null),
            _ => return Err(format_err(format!("section `{key}` must hold `ros__parameters`"))),
        };
        if !params.is_mapping() && !params.is_null() {
            return Err(format_err(format!("`{key}.ros__parameters` must be a mapping")));
        }
        matching.push((rank, params));
    }
    matching.sort_by_key(|(rank, _)| *rank);
    let mut tree = Value::Mapping(Mapping::new());
    for (_, params) in matching {
        // ROS 2 also accepts dotted keys inside a file; nest them like `-p` names.
        if let Value::Mapping(m) = params {
            for (k, v) in m {
                if let Some(name) = k.as_str() {
                    let mut nested = Value::Mapping(Mapping::new());
                    set_param(&mut nested, name, v);
                    merge(&mut tree, nested);
                }
            }
        }
    }
    Ok(tree)
}

/// The parameter tree a node starts from: `world` filled from a world config YAML file when one is given
/// (the nodes' `--config` flag).
pub fn base_with_world_file(path: Option<&Path>) -> Result<Value, ParamsError> {
    let mut base = Value::Null;
    if let Some(path) = path {
        let text = std::fs::read_to_string(path)
            .map_err(|source| ParamsError::Read { path: path.display().to_string(), source })?;
        let world: Value = serde_yaml::from_str(&text)
            .map_err(|e| ParamsError::Format { path: path.display().to_string(), reason: e.to_string() })?;
        set_param(&mut base, "world", world);
    }
    Ok(base)
}

/// Resolves the parameters of node `fqn` into `T`, starting from `base` and applying the params files,
/// `-p` values and `overrides` (the program's own flags) in that order.
pub fn resolve<T: DeserializeOwned>(
    mut base: Value,
    ros: &RosArgs,
    fqn: &str,
    overrides: &[(String, Value)],
) -> Result<T, ParamsError> {
    for file in &ros.params_files {
        merge(&mut base, params_from_file(file, fqn)?);
    }
    for (name, value) in ros.params.iter().chain(overrides) {
        set_param(&mut base, name, value.clone());
    }
    if base.is_null() {
        base = Value::Mapping(Mapping::new());
    }
    serde_path_to_error::deserialize(base)
        .map_err(|e| ParamsError::Invalid { path: e.path().to_string(), reason: e.inner().to_string() })
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Deserialize, PartialEq, Default)]
    #[serde(default, deny_unknown_fields)]
    struct Inner {
        a: i64,
        b: f64,
    }

    #[derive(Debug, Deserialize, PartialEq, Default)]
    #[serde(default, deny_unknown_fields)]
    struct Params {
        uav_id: u32,
        name: String,
        inner: Inner,
    }

    #[test]
    fn files_then_p_then_overrides_with_specificity() {
        let dir = std::env::temp_dir().join(format!("aeris-params-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("fleet.yaml");
        std::fs::write(
            &file,
            "/uav1/actor:\n  ros__parameters:\n    uav_id: 1\n    inner.b: 2.5\n/**:\n  ros__parameters:\n    name: \
                base\n    inner:\n      a: 7\n      b: 1.0\n/uav0/actor:\n  ros__parameters:\n    uav_id: 9\n",
        )
        .unwrap();
        let ros = RosArgs {
            params_files: vec![file.clone()],
            params: vec![("inner.a".into(), Value::from(8))],
            ..Default::default()
        };
        let p: Params = resolve(Value::Null, &ros, "/uav1/actor", &[]).unwrap();
        assert_eq!(p, Params { uav_id: 1, name: "base".into(), inner: Inner { a: 8, b: 2.5 } });
        let p: Params = resolve(Value::Null, &ros, "/uav1/actor", &[("name".into(), Value::from("cli"))]).unwrap();
        assert_eq!(p.name, "cli");
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn unknown_or_mistyped_parameters_name_their_path() {
        let ros = RosArgs { params: vec![("inner.c".into(), Value::from(1))], ..Default::default() };
        let err = resolve::<Params>(Value::Null, &ros, "/n", &[]).unwrap_err().to_string();
        assert!(err.contains("inner") && err.contains("`c`"), "{err}");
        let ros = RosArgs { params: vec![("uav_id".into(), Value::from("three"))], ..Default::default() };
        let err = resolve::<Params>(Value::Null, &ros, "/n", &[]).unwrap_err().to_string();
        assert!(err.contains("parameter `uav_id`"), "{err}");
    }
}

/// A node's resolved settings as ROS 2 parameters: every leaf of `settings` (nested structs and maps as
/// dotted names, `world.num_uavs`) with the ROS type its value has. A `null` is declared unset; a list of
/// booleans, integers, numbers or strings becomes that array type; anything else (a list of mixed or nested
/// values) is declared as its YAML text.
pub fn ros_parameters<P: serde::Serialize>(settings: &P) -> Result<Vec<ros2_client::Parameter>, ParamsError> {
    let tree = serde_yaml::to_value(settings)
        .map_err(|e| ParamsError::Invalid { path: "<settings>".into(), reason: e.to_string() })?;
    let mut out = Vec::new();
    flatten(&tree, "", &mut out);
    Ok(out)
}

fn flatten(value: &Value, name: &str, out: &mut Vec<ros2_client::Parameter>) {
    use ros2_client::ParameterValue as P;
    let yaml_text = |v: &Value| serde_yaml::to_string(v).unwrap_or_default().trim_end().to_string();
    let leaf = match value {
        Value::Mapping(map) => {
            for (key, v) in map {
                let key = key.as_str().map_or_else(|| yaml_text(key), str::to_string);
                flatten(v, &if name.is_empty() { key.clone() } else { format!("{name}.{key}") }, out);
            }
            return;
        }
        Value::Tagged(tagged) => return flatten(&tagged.value, name, out),
        Value::Null => P::NotSet,
        Value::Bool(b) => P::Boolean(*b),
        Value::Number(n) => n.as_i64().map_or_else(|| P::Double(n.as_f64().unwrap_or(f64::NAN)), P::Integer),
        Value::String(text) => P::String(text.clone()),
        Value::Sequence(items) => {
            let all = |f: fn(&Value) -> bool| items.iter().all(f);
            if items.is_empty() || all(Value::is_string) {
                P::StringArray(items.iter().filter_map(|v| v.as_str().map(str::to_string)).collect())
            } else if all(Value::is_bool) {
                P::BooleanArray(items.iter().filter_map(Value::as_bool).collect())
            } else if all(Value::is_i64) {
                P::IntegerArray(items.iter().filter_map(Value::as_i64).collect())
            } else if all(Value::is_number) {
                P::DoubleArray(items.iter().filter_map(Value::as_f64).collect())
            } else {
                P::String(yaml_text(value))
            }
        }
    };
    out.push(ros2_client::Parameter { name: name.to_string(), value: leaf });
}

#[cfg(test)]
mod declared {
    use super::*;
    use ros2_client::ParameterValue as P;

    #[test]
    fn settings_become_typed_dotted_parameters() {
        #[derive(serde::Serialize)]
        struct Inner {
            num_uavs: usize,
            weights: Vec<f64>,
        }
        #[derive(serde::Serialize)]
        struct Settings {
            policy: String,
            uav_id: Option<u32>,
            noise: f64,
            on: bool,
            world: Inner,
            sizes: Vec<u32>,
        }
        let s = Settings {
            policy: "heuristic".into(),
            uav_id: None,
            noise: 0.5,
            on: true,
            world: Inner { num_uavs: 3, weights: vec![1.0, 0.5] },
            sizes: vec![256, 256],
        };
        let got: Vec<(String, String)> =
            ros_parameters(&s).unwrap().into_iter().map(|p| (p.name, format!("{:?}", p.value))).collect();
        let want = [
            ("policy", P::String("heuristic".into())),
            ("uav_id", P::NotSet),
            ("noise", P::Double(0.5)),
            ("on", P::Boolean(true)),
            ("world.num_uavs", P::Integer(3)),
            ("world.weights", P::DoubleArray(vec![1.0, 0.5])),
            ("sizes", P::IntegerArray(vec![256, 256])),
        ]
        .map(|(n, v)| (n.to_string(), format!("{v:?}")));
        assert_eq!(got, want);
    }
}
