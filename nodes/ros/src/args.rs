//! ROS 2 command-line conventions, which ros2-client leaves to the application: everything after
//! `--ros-args` (up to a lone `--`) is `-r __ns:=`, `-r __node:=`, `-r from:=to`, `-p name:=value`,
//! `--params-file FILE`, `-e ENCLAVE`, `--log-level [NAME:=]LEVEL` and `--enable-/--disable-rosout-logs`;
//! the rest is the program's own arguments.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ArgsError {
    #[error("--ros-args: `{flag}` needs an argument")]
    MissingValue { flag: String },
    #[error("--ros-args: `{0}` is not of the form name:=value")]
    NotAssignment(String),
    #[error(
        "--ros-args: unknown or unsupported flag `{0}` (supported: -r/--remap, -p/--param, --params-file, \
        -e/--enclave, --log-level, --enable-rosout-logs, --disable-rosout-logs)"
    )]
    UnknownFlag(String),
    #[error(
        "--ros-args: --log-level `{0}` is not [NAME:=]LEVEL with LEVEL one of debug, info, warn, error, fatal, unset"
    )]
    BadLogLevel(String),
    #[error("--ros-args: parameter `{name}` has a value that is not YAML: {reason}")]
    BadValue { name: String, reason: String },
}

/// What the `--ros-args` section of a command line says.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RosArgs {
    /// `-r __ns:=/uav0`
    pub namespace: Option<String>,
    /// `-r __node:=actor`
    pub node_name: Option<String>,
    /// Other `-r from:=to` topic remaps.
    pub remaps: Vec<(String, String)>,
    /// `-p name:=value`, values parsed as YAML the way ROS 2 does.
    pub params: Vec<(String, serde_yaml::Value)>,
    /// `--params-file FILE`, in order.
    pub params_files: Vec<PathBuf>,
    /// `-e/--enclave /uav0/actor`: the SROS2 enclave whose keys this node uses when DDS Security is on.
    pub enclave: Option<String>,
    /// `--log-level [NAME:=]LEVEL`, in order.
    pub log_levels: Vec<LogLevel>,
    /// `--enable-rosout-logs` / `--disable-rosout-logs` (the last one wins); unset means on, as in ROS 2.
    pub rosout: Option<bool>,
}

impl RosArgs {
    /// `/ns/name` of a node whose defaults are `default_namespace` and `default_name`, after the
    /// `__ns` and `__node` remaps: the key of its section in a params file.
    pub fn fully_qualified_name(&self, default_namespace: &str, default_name: &str) -> String {
        let ns = self.namespace.as_deref().unwrap_or(default_namespace).trim_end_matches('/');
        format!("{ns}/{}", self.node_name.as_deref().unwrap_or(default_name))
    }

    /// Applies the topic remaps to a fully qualified topic name.
    pub fn remap(&self, topic: &str) -> String {
        self.remaps.iter().find(|(from, _)| from == topic).map_or_else(|| topic.to_string(), |(_, to)| to.clone())
    }
}

/// Splits `argv` (without the program name) into the program's own arguments and the ROS arguments.
/// Several `--ros-args` sections are allowed, each ending at `--` or at the end.
pub fn split_ros_args<I: IntoIterator<Item = String>>(argv: I) -> Result<(Vec<String>, RosArgs), ArgsError> {
    let mut own = Vec::new();
    let mut ros = RosArgs::default();
    let mut it = argv.into_iter();
    while let Some(arg) = it.next() {
        if arg != "--ros-args" {
            own.push(arg);
            continue;
        }
        while let Some(flag) = it.next() {
            let mut value = |flag: &str| it.next().ok_or_else(|| ArgsError::MissingValue { flag: flag.to_string() });
            match flag.as_str() {
                "--" => break,
                "-r" | "--remap" => {
                    let (from, to) = assignment(&value(&flag)?)?;
                    match from.as_str() {
                        // `/fleet_a/` is `/fleet_a`, so a launch file can write `$(var namespace)/`.
                        "__ns" => ros.namespace = Some(format!("/{}", to.trim_matches('/'))),
                        "__node" | "__name" => ros.node_name = Some(to),
                        _ => ros.remaps.push((from, to)),
                    }
                }
                "-p" | "--param" => {
                    let (name, text) = assignment(&value(&flag)?)?;
                    let parsed = serde_yaml::from_str(&text)
                        .map_err(|e| ArgsError::BadValue { name: name.clone(), reason: e.to_string() })?;
                    ros.params.push((name, parsed));
                }
                "--params-file" => ros.params_files.push(PathBuf::from(value(&flag)?)),
                "-e" | "--enclave" => ros.enclave = Some(value(&flag)?),
                "--log-level" => ros.log_levels.push(LogLevel::parse(&value(&flag)?)?),
                "--enable-rosout-logs" => ros.rosout = Some(true),
                "--disable-rosout-logs" => ros.rosout = Some(false),
                other => return Err(ArgsError::UnknownFlag(other.to_string())),
            }
        }
    }
    Ok((own, ros))
}

/// One `--log-level` argument: `LEVEL` for everything, `NAME:=LEVEL` for one logger.
#[derive(Debug, Clone, PartialEq)]
pub struct LogLevel {
    pub logger: Option<String>,
    /// A tracing level name; `None` for ROS 2's `unset` (the logger keeps what the filter gives it).
    pub level: Option<&'static str>,
}

impl LogLevel {
    pub fn parse(text: &str) -> Result<LogLevel, ArgsError> {
        let (logger, level) = match text.split_once(":=") {
            Some((name, level)) if !name.is_empty() => (Some(name.replace('.', "::")), level),
            Some(_) => return Err(ArgsError::BadLogLevel(text.to_string())),
            None => (None, text),
        };
        let level = match level.to_ascii_lowercase().as_str() {
            "debug" => Some("debug"),
            "info" => Some("info"),
            "warn" => Some("warn"),
            // tracing has no level above error.
            "error" | "fatal" => Some("error"),
            "unset" => None,
            _ => return Err(ArgsError::BadLogLevel(text.to_string())),
        };
        Ok(LogLevel { logger, level })
    }

    pub(crate) fn directive(&self) -> Option<String> {
        let level = self.level?;
        Some(match &self.logger {
            Some(name) => format!("{name}={level}"),
            None => level.to_string(),
        })
    }
}

fn assignment(text: &str) -> Result<(String, String), ArgsError> {
    text.split_once(":=")
        .filter(|(name, _)| !name.is_empty())
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .ok_or_else(|| ArgsError::NotAssignment(text.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn split(args: &[&str]) -> Result<(Vec<String>, RosArgs), ArgsError> {
        split_ros_args(args.iter().map(|s| s.to_string()))
    }

    #[test]
    fn splits_own_and_ros_arguments() {
        let (own, ros) = split(&[
            "--policy",
            "heuristic",
            "--ros-args",
            "-r",
            "__ns:=/uav2",
            "-r",
            "__node:=pilot",
            "-p",
            "uav_id:=2",
            "-p",
            "world.reward.collision:=5.5",
            "--params-file",
            "fleet.yaml",
            "-r",
            "/a:=/b",
            "--",
            "--verbose",
        ])
        .unwrap();
        assert_eq!(own, ["--policy", "heuristic", "--verbose"]);
        assert_eq!(ros.namespace.as_deref(), Some("/uav2"));
        assert_eq!(ros.node_name.as_deref(), Some("pilot"));
        assert_eq!(ros.params[0], ("uav_id".to_string(), serde_yaml::Value::from(2)));
        assert_eq!(ros.params[1].1, serde_yaml::Value::from(5.5));
        assert_eq!(ros.params_files, [PathBuf::from("fleet.yaml")]);
        assert_eq!(ros.remap("/a"), "/b");
        assert_eq!(ros.remap("/c"), "/c");
    }

    #[test]
    fn fully_qualified_names_follow_the_remaps() {
        let (_, ros) = split(&["--ros-args", "-r", "__ns:=/uav4/"]).unwrap();
        assert_eq!(ros.fully_qualified_name("/uav0", "actor"), "/uav4/actor");
        assert_eq!(ros.namespace.as_deref(), Some("/uav4"));
        let (_, root) = split(&["--ros-args", "-r", "__ns:=/"]).unwrap();
        assert_eq!(root.namespace.as_deref(), Some("/"));
        assert_eq!(RosArgs::default().fully_qualified_name("/", "world"), "/world");
    }

    #[test]
    fn bad_ros_arguments_are_clear_errors() {
        assert_eq!(split(&["--ros-args", "-p"]), Err(ArgsError::MissingValue { flag: "-p".into() }));
        assert_eq!(split(&["--ros-args", "-p", "x=3"]), Err(ArgsError::NotAssignment("x=3".into())));
        assert_eq!(split(&["--ros-args", "--log-level", "x"]), Err(ArgsError::BadLogLevel("x".into())));
        assert_eq!(
            split(&["--ros-args", "--log-file-name", "f"]),
            Err(ArgsError::UnknownFlag("--log-file-name".into()))
        );
        let (_, ros) = split(&["--ros-args", "--log-level", "debug", "--disable-rosout-logs"]).unwrap();
        assert_eq!((ros.log_levels.len(), ros.rosout), (1, Some(false)));
        assert!(matches!(split(&["--ros-args", "-p", "x:=[1,"]), Err(ArgsError::BadValue { .. })));
    }

    #[test]
    fn log_levels_take_ros_severities_and_logger_names() {
        assert_eq!(LogLevel::parse("DEBUG").unwrap(), LogLevel { logger: None, level: Some("debug") });
        assert_eq!(LogLevel::parse("fatal").unwrap().level, Some("error"));
        let named = LogLevel::parse("rustdds.discovery:=info").unwrap();
        assert_eq!(named.directive().as_deref(), Some("rustdds::discovery=info"));
        assert_eq!(LogLevel::parse("aeris_world:=unset").unwrap().directive(), None);
        for bad in ["loud", ":=debug", "x:=verbose", ""] {
            assert_eq!(LogLevel::parse(bad), Err(ArgsError::BadLogLevel(bad.to_string())), "{bad}");
        }
    }
}
