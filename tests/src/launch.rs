//! A reader of the subset of ROS 2's YAML launch format that `launch_scripts/fleet.launch.yaml` uses, so a
//! test can check the file and fly the fleet it describes without a ROS install (ROS's `launch` package is
//! not on PyPI). The subset: `arg` (name, default, description) and `executable` (name, cmd, if, output,
//! on_exit) entries; the `$(var NAME)`, `$(dirname)` and `$(eval 'A OP B')` substitutions, with OP one of
//! `>`, `>=`, `<`, `<=`, `==` between integers. Anything else in the file is an error naming it, so the test
//! fails rather than skipping what it does not understand.

use anyhow::{anyhow, bail, Context, Result};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    launch: Vec<Entry>,
}

/// One action of the list: a map with a single key naming its kind.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Entry {
    arg: Option<Arg>,
    executable: Option<Executable>,
}

/// A declared launch argument.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Arg {
    pub name: String,
    pub default: Option<String>,
    pub description: Option<String>,
}

/// An `executable` entry as written, before substitution.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Executable {
    pub name: String,
    pub cmd: String,
    #[serde(rename = "if")]
    pub condition: Option<String>,
    pub output: Option<String>,
    pub on_exit: Option<String>,
}

/// A launch file: its arguments and executables, and the folder `$(dirname)` stands for.
#[derive(Debug)]
pub struct LaunchFile {
    pub args: Vec<Arg>,
    pub executables: Vec<Executable>,
    dir: PathBuf,
}

/// A process the launch starts, after substitution.
#[derive(Debug, Clone, PartialEq)]
pub struct Process {
    pub name: String,
    pub argv: Vec<String>,
    /// `on_exit: shutdown`: its exit ends the launch.
    pub ends_launch: bool,
}

impl LaunchFile {
    pub fn read(path: &Path) -> Result<LaunchFile> {
        let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        let file: File = serde_yaml::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
        let (mut args, mut executables) = (Vec::new(), Vec::new());
        for entry in file.launch {
            match entry {
                Entry { arg: Some(a), executable: None } => args.push(a),
                Entry { arg: None, executable: Some(e) } => executables.push(e),
                other => bail!("{}: an entry must be one `arg` or one `executable`: {other:?}", path.display()),
            }
        }
        let dir = path.parent().map_or_else(|| PathBuf::from("."), Path::to_path_buf);
        Ok(LaunchFile { args, executables, dir })
    }

    /// The processes started with `overrides` (`name:=value` on the `ros2 launch` command line) over the
    /// defaults, in file order; an executable whose `if` is false is left out.
    pub fn processes(&self, overrides: &[(&str, &str)]) -> Result<Vec<Process>> {
        let mut values: BTreeMap<String, String> = BTreeMap::new();
        for (name, value) in overrides {
            if !self.args.iter().any(|a| a.name == *name) {
                bail!("`{name}` is not an argument of this launch file");
            }
            values.insert(name.to_string(), value.to_string());
        }
        // Defaults may use substitutions themselves (`$(dirname)`), and earlier arguments.
        for arg in &self.args {
            if values.contains_key(&arg.name) {
                continue;
            }
            let default = arg.default.as_ref().ok_or_else(|| anyhow!("argument `{}` has no value", arg.name))?;
            let value = self.substitute(default, &values)?;
            values.insert(arg.name.clone(), value);
        }
        let mut out = Vec::new();
        for e in &self.executables {
            if let Some(condition) = &e.condition {
                if !truth(&self.substitute(condition, &values)?).with_context(|| format!("`if` of {}", e.name))? {
                    continue;
                }
            }
            let cmd = self.substitute(&e.cmd, &values).with_context(|| format!("cmd of {}", e.name))?;
            let ends_launch = match e.on_exit.as_deref() {
                None => false,
                Some("shutdown") => true,
                Some(other) => bail!("{}: on_exit `{other}` is not supported", e.name),
            };
            out.push(Process {
                name: e.name.clone(),
                argv: cmd.split_whitespace().map(String::from).collect(),
                ends_launch,
            });
        }
        Ok(out)
    }

    /// Replaces substitutions innermost first (`$(eval '$(var uavs) > 2')` takes the variable first).
    fn substitute(&self, text: &str, values: &BTreeMap<String, String>) -> Result<String> {
        let mut s = text.to_string();
        while let Some(start) = s.rfind("$(") {
            let len = s[start..].find(')').ok_or_else(|| anyhow!("unclosed substitution in `{text}`"))?;
            let inner = &s[start + 2..start + len];
            let (kind, body) = inner.split_once(' ').unwrap_or((inner, ""));
            let value = match kind {
                "var" => values.get(body).cloned().ok_or_else(|| anyhow!("`$(var {body})`: no such argument"))?,
                "dirname" if body.is_empty() => self.dir.display().to_string(),
                "eval" => eval(body)?,
                _ => bail!("substitution `$({inner})` is not supported"),
            };
            s.replace_range(start..start + len + 1, &value);
        }
        Ok(s)
    }
}

/// `'3 > 2'` → `True`, as Python's `eval` would print it.
fn eval(expression: &str) -> Result<String> {
    let quoted = expression.trim();
    let body = quoted
        .strip_prefix('\'')
        .and_then(|s| s.strip_suffix('\''))
        .ok_or_else(|| anyhow!("eval `{quoted}`: expected a quoted expression"))?;
    let parts: Vec<&str> = body.split_whitespace().collect();
    let [a, op, b] = parts.as_slice() else { bail!("eval `{body}`: expected `A OP B`") };
    let number = |x: &str| x.parse::<i64>().with_context(|| format!("eval `{body}`: `{x}` is not an integer"));
    let (a, b) = (number(a)?, number(b)?);
    let holds = match *op {
        ">" => a > b,
        ">=" => a >= b,
        "<" => a < b,
        "<=" => a <= b,
        "==" => a == b,
        _ => bail!("eval `{body}`: operator `{op}` is not supported"),
    };
    Ok(if holds { "True" } else { "False" }.to_string())
}

/// A launch condition's value, as ROS 2 launch reads it.
fn truth(value: &str) -> Result<bool> {
    match value.trim().to_ascii_lowercase().as_str() {
        "true" | "1" => Ok(true),
        "false" | "0" => Ok(false),
        other => bail!("`{other}` is not a boolean"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn substitutions_and_conditions() {
        assert_eq!(eval("'3 > 2'").unwrap(), "True");
        assert_eq!(eval("'2 >= 3'").unwrap(), "False");
        assert!(eval("'a > 2'").is_err() && eval("3 > 2").is_err() && eval("'3 ~ 2'").is_err());
        assert!(truth("True").unwrap() && !truth("false").unwrap() && truth("maybe").is_err());
        let file = LaunchFile { args: vec![], executables: vec![], dir: PathBuf::from("/here") };
        let values = BTreeMap::from([("n".to_string(), "4".to_string())]);
        assert_eq!(file.substitute("$(dirname)/x $(eval '$(var n) > 3')", &values).unwrap(), "/here/x True");
        assert!(file.substitute("$(var m)", &values).is_err());
        assert!(file.substitute("$(find-pkg-share x)", &values).is_err());
    }
}
