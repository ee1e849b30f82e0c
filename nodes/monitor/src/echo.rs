//! `aeris-topic echo`: one AERIS topic's messages as YAML documents separated by `---`, in the style of
//! `ros2 topic echo`: sequences and strings longer than `--truncate-length` (ros2's default 128) cut
//! after that many elements with `'...'` (strings: `...` appended), as ros2's `message_to_yaml` does,
//! unless `--full-length`; `--field a.b` prints one field. Besides the AERIS topics, `/rosout` and
//! `/parameter_events`; and a topic of any other name whose type the graph advertises as one of the AERIS
//! types (a remapped or replayed topic), as ros2 learns a topic's type from discovery.

use crate::receive::{receive_parameter_events, receive_rosout, topic_of, Receive, Sink};
use aeris_ros::RosNode;
use anyhow::{bail, Result};
use serde_yaml::Value;
use std::time::Duration;

/// ros2 topic echo's `--truncate-length` default.
const DEFAULT_TRUNCATE_LENGTH: usize = 128;

#[derive(clap::Args, Debug)]
pub struct Args {
    topic: String,
    /// Stop after this many messages.
    #[arg(long)]
    count: Option<usize>,
    /// Print the first message and stop (as `--count 1`; ros2's flag).
    #[arg(long, conflicts_with = "count")]
    once: bool,
    /// Stop after this many seconds.
    #[arg(long)]
    timeout_s: Option<f64>,
    /// The length to truncate arrays and strings to (ros2's default).
    #[arg(long, short = 'l', default_value_t = DEFAULT_TRUNCATE_LENGTH)]
    truncate_length: usize,
    /// Print every element of arrays and strings longer than `--truncate-length`.
    #[arg(long, short = 'f')]
    full_length: bool,
    /// Print only this field of each message (`.` selects sub-fields, e.g. `header.stamp`).
    #[arg(long)]
    field: Option<String>,
    /// How long to wait for the graph to advertise a topic that is not an AERIS one (its type is learned
    /// from discovery).
    #[arg(long, default_value_t = 2.0)]
    wait_s: f64,
}

pub fn run(node: &mut RosNode, args: Args) -> Result<()> {
    let timeout = args.timeout_s.map(Duration::from_secs_f64);
    let count = if args.once { Some(1) } else { args.count };
    let sink = Yaml { truncate_length: (!args.full_length).then_some(args.truncate_length), field: args.field };
    match args.topic.as_str() {
        "/rosout" | "rosout" => return receive_rosout(node, count, timeout, sink),
        "/parameter_events" | "parameter_events" => return receive_parameter_events(node, count, timeout, sink),
        _ => {}
    }
    let topic = topic_of(node, &args.topic, Duration::from_secs_f64(args.wait_s.max(0.0)))?;
    topic.visit(Receive { node, name: &args.topic, count, timeout, sink })
}

/// Each message (or its `field`) as one YAML document, truncated as ros2 truncates.
struct Yaml {
    truncate_length: Option<usize>,
    field: Option<String>,
}

impl Sink for Yaml {
    fn take<M: serde::Serialize>(&mut self, msg: &M) -> Result<()> {
        out!("{}---", self.document(serde_yaml::to_value(msg)?)?);
        Ok(())
    }
}

impl Yaml {
    fn document(&self, msg: Value) -> Result<String> {
        let mut value = msg;
        if let Some(path) = &self.field {
            for key in path.split('.') {
                let Value::Mapping(mut fields) = value else {
                    bail!("Invalid field '{path}': `{key}` is not a field of a scalar or a sequence")
                };
                let Some(inner) = fields.remove(key) else { bail!("Invalid field '{path}': no field `{key}`") };
                value = inner;
            }
        }
        if let Some(n) = self.truncate_length {
            truncate(&mut value, n);
        }
        Ok(serde_yaml::to_string(&value)?)
    }
}

/// ros2's truncation: a sequence longer than `n` keeps its first `n` elements and a last `'...'`, a string
/// longer than `n` its first `n` characters followed by `...`; inside every element and field alike.
fn truncate(value: &mut Value, n: usize) {
    match value {
        Value::String(s) if s.chars().count() > n => {
            *s = s.chars().take(n).chain("...".chars()).collect();
        }
        Value::Sequence(items) => {
            let cut = items.len() > n;
            items.truncate(n);
            items.iter_mut().for_each(|item| truncate(item, n));
            if cut {
                items.push(Value::String("...".into()));
            }
        }
        Value::Mapping(fields) => fields.values_mut().for_each(|v| truncate(v, n)),
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn yaml(truncate_length: Option<usize>, field: Option<&str>, msg: &str) -> Result<String> {
        Yaml { truncate_length, field: field.map(String::from) }.document(serde_yaml::from_str(msg).unwrap())
    }

    #[test]
    fn long_sequences_and_strings_are_cut_as_ros2_cuts_them() {
        // What rosidl_runtime_py's message_to_yaml(msg, truncate_length=2) prints for the same message.
        let msg = "name: abcdef\ndata: [1.5, 2.5, 3.5]\nshort: [1, 2]\nnested:\n- {v: [1, 2, 3]}\n";
        let cut =
            "name: ab...\ndata:\n- 1.5\n- 2.5\n- '...'\nshort:\n- 1\n- 2\nnested:\n- v:\n  - 1\n  - 2\n  - '...'\n";
        assert_eq!(yaml(Some(2), None, msg).unwrap(), cut);
        let whole = yaml(None, None, msg).unwrap();
        assert!(whole.contains("abcdef") && whole.contains("- 3.5") && !whole.contains("..."), "{whole}");
    }

    #[test]
    fn a_field_path_selects_one_field_and_a_wrong_one_is_named() {
        let msg = "header:\n  stamp: {sec: 4, nanosec: 5}\n  frame_id: world\nslot: 3\n";
        assert_eq!(yaml(Some(128), Some("header.stamp"), msg).unwrap(), "sec: 4\nnanosec: 5\n");
        assert_eq!(yaml(Some(128), Some("slot"), msg).unwrap(), "3\n");
        let err = yaml(Some(128), Some("header.stamp.sec.x"), msg).unwrap_err().to_string();
        assert!(err.contains("Invalid field 'header.stamp.sec.x'"), "{err}");
        let err = yaml(Some(128), Some("header.nope"), msg).unwrap_err().to_string();
        assert!(err.contains("no field `nope`"), "{err}");
    }
}
