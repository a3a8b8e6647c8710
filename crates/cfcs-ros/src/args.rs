//! ROS 2 command-line conventions for nodes that are not built on rcl: `--ros-args` with
//! remapping (`-r from:=to`, `__ns`, `__node`), parameters (`-p name:=value`,
//! `--params-file FILE` in the ROS YAML layout) and name resolution (relative, `~/` private and
//! absolute names), as `rcl` does them.

use std::collections::BTreeMap;
use std::path::Path;

use thiserror::Error;
use yaml_rust2::{Yaml, YamlLoader};

/// A parameter value as the command line or a params file gives it.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    /// `true` / `false`.
    Bool(bool),
    /// An integer.
    Integer(i64),
    /// A float.
    Double(f64),
    /// Anything else.
    String(String),
}

impl Value {
    /// Parses a `-p` value with YAML scalar rules (`true`, `3`, `0.5`, `abc`).
    pub fn parse(s: &str) -> Self {
        match YamlLoader::load_from_str(s)
            .ok()
            .and_then(|d| d.into_iter().next())
        {
            Some(y) => Self::from_yaml(&y).unwrap_or_else(|| Value::String(s.to_string())),
            None => Value::String(s.to_string()),
        }
    }

    fn from_yaml(y: &Yaml) -> Option<Self> {
        Some(match y {
            Yaml::Boolean(b) => Value::Bool(*b),
            Yaml::Integer(i) => Value::Integer(*i),
            Yaml::Real(_) => Value::Double(y.as_f64()?),
            Yaml::String(s) => Value::String(s.clone()),
            _ => return None,
        })
    }
}

/// Errors in `--ros-args`.
#[derive(Debug, Error)]
pub enum ArgsError {
    /// A flag lacks its value.
    #[error("{0} needs a value")]
    MissingValue(String),
    /// Not `name:=value`.
    #[error("expected NAME:=VALUE, got {0:?}")]
    NotAssignment(String),
    /// The params file cannot be read or parsed.
    #[error("params file {path}: {reason}")]
    ParamsFile {
        /// File.
        path: String,
        /// Why.
        reason: String,
    },
    /// An argument this node does not know.
    #[error("unknown argument {0:?} (ROS arguments go after --ros-args)")]
    Unknown(String),
    /// A bad node or namespace name.
    #[error("invalid {what} {name:?}: {reason}")]
    BadName {
        /// Node name or namespace.
        what: &'static str,
        /// The name.
        name: String,
        /// Why.
        reason: &'static str,
    },
}

/// The parsed ROS arguments of one node.
#[derive(Clone, Debug, Default)]
pub struct RosArgs {
    /// Node name (default or `__node:=`).
    pub node: String,
    /// Namespace, absolute (default `/` or `__ns:=`).
    pub namespace: String,
    /// Topic and service remappings `(from, to)`, as given.
    pub remaps: Vec<(String, String)>,
    /// Parameter overrides, params files first, then `-p` in order.
    pub params: BTreeMap<String, Value>,
    /// Arguments before `--ros-args` (node-specific).
    pub extra: Vec<String>,
}

fn split_assign(s: &str) -> Result<(String, String), ArgsError> {
    s.split_once(":=")
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .ok_or_else(|| ArgsError::NotAssignment(s.to_string()))
}

fn valid_token(s: &str) -> bool {
    !s.is_empty()
        && !s.starts_with(|c: char| c.is_ascii_digit())
        && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
}

impl RosArgs {
    /// Parses `args` (without the program name) for a node named `default_node` by default.
    pub fn parse<I: IntoIterator<Item = String>>(
        default_node: &str,
        args: I,
    ) -> Result<Self, ArgsError> {
        let mut out = RosArgs {
            node: default_node.to_string(),
            namespace: "/".to_string(),
            ..Default::default()
        };
        let mut it = args.into_iter();
        let mut in_ros = false;
        let mut cli_params = Vec::new();
        while let Some(a) = it.next() {
            if !in_ros {
                if a == "--ros-args" {
                    in_ros = true;
                } else {
                    out.extra.push(a);
                }
                continue;
            }
            let mut value = |flag: &str| {
                it.next()
                    .ok_or_else(|| ArgsError::MissingValue(flag.into()))
            };
            match a.as_str() {
                "--" => in_ros = false,
                "--ros-args" => {}
                "-r" | "--remap" => {
                    let (from, to) = split_assign(&value(&a)?)?;
                    // `node_name:from:=to` applies to one node only.
                    let from = match from.split_once(':') {
                        Some((node, f)) if !f.is_empty() && !node.contains('/') => {
                            if node != out.node && node != default_node {
                                continue;
                            }
                            f.to_string()
                        }
                        _ => from,
                    };
                    match from.as_str() {
                        "__ns" => out.namespace = to,
                        "__node" | "__name" => out.node = to,
                        _ => out.remaps.push((from, to)),
                    }
                }
                "-p" | "--param" => cli_params.push(split_assign(&value(&a)?)?),
                "--params-file" => {
                    let path = value(&a)?;
                    let file = load_params_file(Path::new(&path), &out.node, &out.namespace)?;
                    out.params.extend(file);
                }
                "--log-level" | "--enclave" | "-e" => {
                    value(&a)?;
                }
                "--disable-rosout-logs"
                | "--disable-stdout-logs"
                | "--enable-rosout-logs"
                | "--enable-stdout-logs"
                | "--disable-external-lib-logs" => {}
                _ => return Err(ArgsError::Unknown(a)),
            }
        }
        for (k, v) in cli_params {
            out.params.insert(k, Value::parse(&v));
        }
        if !out.namespace.starts_with('/') {
            out.namespace.insert(0, '/');
        }
        if out.namespace.len() > 1 && out.namespace.ends_with('/') {
            out.namespace.pop();
        }
        if !valid_token(&out.node) {
            return Err(ArgsError::BadName {
                what: "node name",
                name: out.node.clone(),
                reason: "letters, digits and '_' only, not starting with a digit",
            });
        }
        if out.namespace != "/" && !out.namespace[1..].split('/').all(valid_token) {
            return Err(ArgsError::BadName {
                what: "namespace",
                name: out.namespace.clone(),
                reason: "'/'-separated tokens of letters, digits and '_'",
            });
        }
        Ok(out)
    }

    /// The fully qualified node name, e.g. `/robot1/cfcs_brain`.
    pub fn fully_qualified_node(&self) -> String {
        join(&self.namespace, &self.node)
    }

    fn expand(&self, name: &str) -> String {
        if let Some(rest) = name.strip_prefix("~/") {
            join(&self.fully_qualified_node(), rest)
        } else if name == "~" {
            self.fully_qualified_node()
        } else if name.starts_with('/') {
            name.to_string()
        } else {
            join(&self.namespace, name)
        }
    }

    /// A node name made fully qualified: a relative name is in this node's namespace, `~/x`
    /// under this node, an absolute one as it is (node names are not remapped).
    pub fn qualify(&self, name: &str) -> String {
        self.expand(name)
    }

    /// Resolves a topic or service name as `rcl` does: expand relative and private names
    /// against the namespace and node, then apply the first remapping whose `from` expands to
    /// the same name.
    pub fn resolve(&self, name: &str) -> String {
        let full = self.expand(name);
        for (from, to) in &self.remaps {
            if self.expand(from) == full {
                return self.expand(to);
            }
        }
        full
    }
}

fn join(ns: &str, name: &str) -> String {
    if ns == "/" {
        format!("/{name}")
    } else {
        format!("{ns}/{name}")
    }
}

/// Reads the parameters that apply to node `node` in namespace `ns` from a ROS params file:
/// top-level keys are node names (`cfcs_brain`, `/ns/cfcs_brain`, or the wildcards `/**` and
/// `**`), each with a `ros__parameters` map; nested maps become dotted names.
pub fn load_params_file(
    path: &Path,
    node: &str,
    ns: &str,
) -> Result<BTreeMap<String, Value>, ArgsError> {
    let err = |reason: String| ArgsError::ParamsFile {
        path: path.display().to_string(),
        reason,
    };
    let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
    let docs = YamlLoader::load_from_str(&text).map_err(|e| err(e.to_string()))?;
    let mut out = BTreeMap::new();
    let fq = join(ns, node);
    for doc in &docs {
        let Some(map) = doc.as_hash() else {
            return Err(err(
                "top level must map node names to ros__parameters".into()
            ));
        };
        for (k, v) in map {
            let key = k.as_str().unwrap_or_default();
            let applies = matches!(key, "/**" | "**") || key == node || key == fq;
            if !applies {
                continue;
            }
            let Some(params) = v["ros__parameters"].as_hash() else {
                return Err(err(format!("{key}: missing ros__parameters")));
            };
            flatten("", params, &mut out, &err)?;
        }
    }
    Ok(out)
}

/// Adds the parameters of `map` (nested maps as dotted names) to `out`; `err` makes the error of
/// the file being read.
fn flatten(
    prefix: &str,
    map: &yaml_rust2::yaml::Hash,
    out: &mut BTreeMap<String, Value>,
    err: &dyn Fn(String) -> ArgsError,
) -> Result<(), ArgsError> {
    for (k, v) in map {
        let name = match k.as_str() {
            Some(s) if prefix.is_empty() => s.to_string(),
            Some(s) => format!("{prefix}.{s}"),
            None => return Err(err(format!("parameter name {k:?} is not a string"))),
        };
        if let Some(h) = v.as_hash() {
            flatten(&name, h, out, err)?;
        } else {
            let value = Value::from_yaml(v)
                .ok_or_else(|| err(format!("{name}: only scalar values are supported")))?;
            out.insert(name, value);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(a: &[&str]) -> RosArgs {
        RosArgs::parse("cfcs_brain", a.iter().map(|s| s.to_string())).unwrap()
    }

    #[test]
    fn remapping_and_names() {
        let a = parse(&[
            "--ros-args",
            "-r",
            "__ns:=/robot1",
            "-r",
            "__node:=brain",
            "-r",
            "cmd_vel:=/k/cmd",
            "-r",
            "other_node:image:=/x",
        ]);
        assert_eq!(a.fully_qualified_node(), "/robot1/brain");
        assert_eq!(a.resolve("cmd_vel"), "/k/cmd");
        assert_eq!(
            a.resolve("image"),
            "/robot1/image",
            "remap for another node ignored"
        );
        assert_eq!(a.resolve("~/end_episode"), "/robot1/brain/end_episode");
        assert_eq!(a.resolve("/clock"), "/clock");
        assert_eq!(a.qualify("cfcs_brain"), "/robot1/cfcs_brain");
        assert_eq!(a.qualify("/cfcs_brain"), "/cfcs_brain");
        assert_eq!(parse(&[]).qualify("cfcs_brain"), "/cfcs_brain");
        let remapped = parse(&["--ros-args", "-r", "cfcs_brain:=/elsewhere"]);
        assert_eq!(
            remapped.qualify("cfcs_brain"),
            "/cfcs_brain",
            "node names are not remapped"
        );
    }

    #[test]
    fn params_cli_and_file_in_order() {
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("p.yaml");
        std::fs::write(
            &f,
            "/**:\n  ros__parameters:\n    seed: 7\n    learning: true\ncfcs_brain:\n  ros__parameters:\n    robot:\n      max_wheel_speed: 0.2\n    name: abc\nother:\n  ros__parameters:\n    seed: 9\n",
        )
        .unwrap();
        let a = parse(&[
            "--ros-args",
            "--params-file",
            f.to_str().unwrap(),
            "-p",
            "seed:=3",
        ]);
        assert_eq!(a.params["seed"], Value::Integer(3));
        assert_eq!(a.params["learning"], Value::Bool(true));
        assert_eq!(a.params["robot.max_wheel_speed"], Value::Double(0.2));
        assert_eq!(a.params["name"], Value::String("abc".into()));
    }

    #[test]
    fn errors_are_reported() {
        let p = |a: &[&str]| RosArgs::parse("n", a.iter().map(|s| s.to_string()));
        assert!(matches!(
            p(&["--ros-args", "-p"]),
            Err(ArgsError::MissingValue(_))
        ));
        assert!(matches!(
            p(&["--ros-args", "-p", "x"]),
            Err(ArgsError::NotAssignment(_))
        ));
        assert!(matches!(
            p(&["--ros-args", "--bogus"]),
            Err(ArgsError::Unknown(_))
        ));
        assert!(matches!(
            p(&["--ros-args", "-r", "__node:=9x"]),
            Err(ArgsError::BadName { .. })
        ));
        assert_eq!(p(&["plain"]).unwrap().extra, vec!["plain".to_string()]);
    }

    #[test]
    fn values_parse_like_yaml() {
        assert_eq!(Value::parse("true"), Value::Bool(true));
        assert_eq!(Value::parse("-4"), Value::Integer(-4));
        assert_eq!(Value::parse("0.5"), Value::Double(0.5));
        assert_eq!(Value::parse("lock_step"), Value::String("lock_step".into()));
    }
}
