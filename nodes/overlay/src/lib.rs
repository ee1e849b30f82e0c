//! Configuration layering, one rule for every layer: a YAML (or JSON) tree laid over another merges
//! mappings key by key and replaces anything else. ROS params files and `-p` values (aeris-ros, which
//! reads every node's parameters), world files and the trainer's algorithm config files (aeris-learn) all
//! go through [`merge`]; the world model itself reads no layers.

use serde::{de::DeserializeOwned, Serialize};
use serde_yaml::Value;

/// Merges `over` into `base`: mappings key by key, anything else replaced.
pub fn merge(base: &mut Value, over: Value) {
    match (base, over) {
        (Value::Mapping(b), Value::Mapping(o)) => {
            for (k, v) in o {
                match b.get_mut(&k) {
                    Some(existing) => merge(existing, v),
                    None => {
                        b.insert(k, v);
                    }
                }
            }
        }
        (b, o) => *b = o,
    }
}

#[derive(Debug, thiserror::Error)]
#[error("{what}: {reason}")]
pub struct OverlayError {
    pub what: String,
    pub reason: String,
}

/// `base` with the keys of the YAML (or JSON) document `text` laid over it; unknown keys are errors naming
/// them where `T` denies them. `what` names the document in errors.
pub fn overlay<T: Serialize + DeserializeOwned>(base: &T, text: &str, what: &str) -> Result<T, OverlayError> {
    let error = |e: serde_yaml::Error| OverlayError { what: what.to_string(), reason: e.to_string() };
    let mut value = serde_yaml::to_value(base).map_err(error)?;
    merge(&mut value, serde_yaml::from_str(text).map_err(error)?);
    serde_yaml::from_value(value).map_err(error)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Inner {
        a: i64,
        b: String,
    }

    #[derive(Debug, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Outer {
        inner: Inner,
        n: f64,
    }

    #[test]
    fn nested_keys_merge_and_unknown_ones_are_named() {
        let base = Outer { inner: Inner { a: 1, b: "x".into() }, n: 0.5 };
        let got = overlay(&base, "inner:\n  a: 7\n", "cfg.yaml").unwrap();
        assert_eq!(got, Outer { inner: Inner { a: 7, b: "x".into() }, n: 0.5 });
        assert_eq!(overlay(&base, r#"{"n": 2}"#, "cfg.json").unwrap().n, 2.0, "JSON is YAML too");
        let err = overlay(&base, "inner:\n  c: 1\n", "cfg.yaml").unwrap_err().to_string();
        assert!(err.starts_with("cfg.yaml: ") && err.contains("unknown field `c`"), "{err}");
    }
}
