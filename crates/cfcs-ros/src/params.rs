//! Declared ROS parameters, kept in ros2-client's own parameter store. Each node lists its
//! parameters as [`Spec`]s (name, default, description, whether it may change while the node
//! runs, and its domain); [`ParamTable`] checks the values given at start (`-p`, params files)
//! and every change requested over ROS later, in one place, and each node reads its typed
//! parameter struct from the table at start. A misspelt name fails there, never mid-run.

use std::collections::BTreeMap;

use ros2_client::ParameterValue;
use thiserror::Error;

use crate::args::Value;

/// The values a parameter may take beyond its type.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Domain {
    /// Any value of the type (doubles must be finite).
    Any,
    /// A number > 0.
    Positive,
    /// A number >= 0.
    NonNegative,
    /// One of these strings.
    OneOf(&'static [&'static str]),
}

impl Domain {
    fn admits(self, v: &Value) -> bool {
        match (self, v) {
            (Domain::Any, _) => true,
            (Domain::Positive, Value::Double(x)) => *x > 0.0,
            (Domain::Positive, Value::Integer(x)) => *x > 0,
            (Domain::NonNegative, Value::Double(x)) => *x >= 0.0,
            (Domain::NonNegative, Value::Integer(x)) => *x >= 0,
            (Domain::OneOf(choices), Value::String(s)) => choices.contains(&s.as_str()),
            _ => false,
        }
    }

    /// The domain as a phrase, for messages and `--help`.
    pub fn describe(self) -> String {
        match self {
            Domain::Any => String::new(),
            Domain::Positive => "must be > 0".into(),
            Domain::NonNegative => "must be >= 0".into(),
            Domain::OneOf(c) => format!(
                "one of {}",
                c.iter()
                    .map(|s| format!("{s:?}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        }
    }
}

/// One declared parameter.
#[derive(Clone, Debug)]
pub struct Spec {
    /// Name.
    pub name: &'static str,
    /// Default value; its variant is the parameter's type.
    pub default: Value,
    /// What it means.
    pub description: &'static str,
    /// May be changed while the node runs.
    pub dynamic: bool,
    /// Values it may take.
    pub domain: Domain,
}

impl Spec {
    /// A read-only parameter taking any value of its type.
    pub const fn new(name: &'static str, default: Value, description: &'static str) -> Self {
        Self {
            name,
            default,
            description,
            dynamic: false,
            domain: Domain::Any,
        }
    }

    /// Marks it changeable at run time.
    pub const fn dynamic(mut self) -> Self {
        self.dynamic = true;
        self
    }

    /// Restricts its values.
    pub const fn within(mut self, domain: Domain) -> Self {
        self.domain = domain;
        self
    }

    /// Coerces `v` to this parameter's type (an integer where a double is expected is fine)
    /// and checks its domain.
    pub fn accept(&self, v: &Value) -> Result<Value, ParamError> {
        let v = match (&self.default, v) {
            (Value::Double(_), Value::Integer(i)) => Value::Double(*i as f64),
            (Value::Bool(_), Value::Bool(_))
            | (Value::Integer(_), Value::Integer(_))
            | (Value::Double(_), Value::Double(_))
            | (Value::String(_), Value::String(_)) => v.clone(),
            (want, got) => {
                return Err(ParamError::Type {
                    name: self.name.to_string(),
                    expected: type_name(want),
                    got: format!("{got:?}"),
                })
            }
        };
        if let Value::Double(x) = v {
            if !x.is_finite() {
                return Err(ParamError::NotFinite {
                    name: self.name.to_string(),
                    value: x,
                });
            }
        }
        if !self.domain.admits(&v) {
            return Err(ParamError::Domain {
                name: self.name.to_string(),
                value: format!("{v:?}"),
                domain: self.domain.describe(),
            });
        }
        Ok(v)
    }
}

fn type_name(v: &Value) -> &'static str {
    match v {
        Value::Bool(_) => "a bool",
        Value::Integer(_) => "an integer",
        Value::Double(_) => "a double",
        Value::String(_) => "a string",
    }
}

/// The parameter every node declares: ROS's `use_sim_time`, built into ros2-client's store
/// (a node that honours it stamps its output with the latest `/clock`).
pub fn use_sim_time(description: &'static str) -> Spec {
    Spec::new("use_sim_time", Value::Bool(false), description).dynamic()
}

/// A node's typed parameters: what it declares, and the struct it reads from them at start.
pub trait NodeParams: Sized {
    /// Every parameter of the node.
    fn specs() -> Vec<Spec>;

    /// The typed parameters from a table of [`NodeParams::specs`].
    fn read(t: &ParamTable) -> Result<Self, ParamError>;

    /// The defaults.
    fn defaults() -> Self {
        Self::read(&ParamTable::new(Self::specs(), &BTreeMap::new()).expect("defaults are valid"))
            .expect("defaults are valid")
    }
}

/// Checks that [`NodeParams::read`] asks for every declared parameter (but ros2-client's own
/// `use_sim_time`): reading fails when any one is missing from the table.
#[cfg(test)]
pub fn assert_every_spec_is_read<P: NodeParams>() {
    for name in P::specs()
        .iter()
        .map(|s| s.name)
        .filter(|n| *n != "use_sim_time")
    {
        let fewer: Vec<Spec> = P::specs().into_iter().filter(|s| s.name != name).collect();
        let t = ParamTable::new(fewer, &BTreeMap::new()).expect("the other defaults are valid");
        assert!(P::read(&t).is_err(), "{name} is declared but never read");
    }
}

/// A parameter value that is refused, with the reason.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum ParamError {
    /// Not a parameter of this node.
    #[error("{0} is not a parameter of this node")]
    Undeclared(String),
    /// Read-only while the node runs.
    #[error("{0} is read-only while the node runs; restart to change it")]
    ReadOnly(String),
    /// The wrong type.
    #[error("parameter {name}: expected {expected}, got {got}")]
    Type {
        /// Parameter.
        name: String,
        /// Its type.
        expected: &'static str,
        /// What was given.
        got: String,
    },
    /// NaN or infinite.
    #[error("parameter {name}: {value} is not finite")]
    NotFinite {
        /// Parameter.
        name: String,
        /// The value.
        value: f64,
    },
    /// Outside the parameter's domain.
    #[error("parameter {name}: {value} {domain}")]
    Domain {
        /// Parameter.
        name: String,
        /// The value.
        value: String,
        /// The domain.
        domain: String,
    },
    /// A type ros2-client can carry but no parameter of ours has (arrays, bytes).
    #[error("parameter {0}: unsupported type")]
    Unsupported(String),
}

/// A node's declared parameters with the values it started with.
#[derive(Clone, Debug)]
pub struct ParamTable {
    specs: Vec<Spec>,
    start: BTreeMap<&'static str, Value>,
    warnings: Vec<String>,
}

impl ParamTable {
    /// Defaults overridden by `overrides`. Overrides of undeclared names become warnings (ROS
    /// ignores them too); ill-typed or out-of-domain values are errors.
    pub fn new(specs: Vec<Spec>, overrides: &BTreeMap<String, Value>) -> Result<Self, ParamError> {
        let mut start: BTreeMap<&'static str, Value> =
            specs.iter().map(|s| (s.name, s.default.clone())).collect();
        let mut warnings = Vec::new();
        for (k, v) in overrides {
            match specs.iter().find(|s| s.name == k) {
                Some(s) => {
                    start.insert(s.name, s.accept(v)?);
                }
                None => warnings.push(format!("ignoring undeclared parameter {k}")),
            }
        }
        Ok(Self {
            specs,
            start,
            warnings,
        })
    }

    /// The overrides that named no parameter.
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// The specs.
    pub fn specs(&self) -> &[Spec] {
        &self.specs
    }

    fn start(&self, name: &str) -> Result<&Value, ParamError> {
        self.start
            .get(name)
            .ok_or_else(|| ParamError::Undeclared(name.to_string()))
    }

    fn typed<T>(
        &self,
        name: &str,
        want: &Value,
        f: impl Fn(&Value) -> Option<T>,
    ) -> Result<T, ParamError> {
        let v = self.start(name)?;
        f(v).ok_or_else(|| ParamError::Type {
            name: name.to_string(),
            expected: type_name(want),
            got: format!("{v:?}"),
        })
    }

    /// The start value of a double parameter.
    pub fn f64(&self, name: &str) -> Result<f64, ParamError> {
        self.typed(name, &Value::Double(0.0), |v| match v {
            Value::Double(x) => Some(*x),
            _ => None,
        })
    }

    /// The start value of an integer parameter.
    pub fn i64(&self, name: &str) -> Result<i64, ParamError> {
        self.typed(name, &Value::Integer(0), |v| match v {
            Value::Integer(x) => Some(*x),
            _ => None,
        })
    }

    /// The start value of a non-negative integer parameter.
    pub fn u64(&self, name: &str) -> Result<u64, ParamError> {
        let x = self.i64(name)?;
        u64::try_from(x).map_err(|_| ParamError::Domain {
            name: name.to_string(),
            value: x.to_string(),
            domain: Domain::NonNegative.describe(),
        })
    }

    /// The start value of a bool parameter.
    pub fn bool(&self, name: &str) -> Result<bool, ParamError> {
        self.typed(name, &Value::Bool(false), |v| match v {
            Value::Bool(x) => Some(*x),
            _ => None,
        })
    }

    /// The start value of a string parameter.
    pub fn string(&self, name: &str) -> Result<String, ParamError> {
        self.typed(name, &Value::String(String::new()), |v| match v {
            Value::String(x) => Some(x.clone()),
            _ => None,
        })
    }

    /// The start value of a string parameter read as one of a `choices!` enum; `None` when
    /// empty (a parameter whose empty value means "the profile's default").
    pub fn choice<T: std::str::FromStr<Err = crate::choice::ParseError>>(
        &self,
        name: &str,
    ) -> Result<Option<T>, ParamError> {
        let s = self.string(name)?;
        if s.is_empty() {
            return Ok(None);
        }
        s.parse()
            .map(Some)
            .map_err(|e: crate::choice::ParseError| ParamError::Domain {
                name: name.into(),
                value: format!("{s:?}"),
                domain: format!("is not {}", e.expected),
            })
    }

    /// Whether `name` is a parameter that may change while the node runs.
    pub fn is_dynamic(&self, name: &str) -> bool {
        self.specs.iter().any(|s| s.name == name && s.dynamic)
    }

    /// The parameters and their start values, to declare them to ros2-client.
    pub fn declarations(&self) -> Vec<(String, ParameterValue)> {
        self.start
            .iter()
            .map(|(k, v)| (k.to_string(), to_ros(v)))
            .collect()
    }

    /// Checks a value ros2-client is asked to store (at declaration, or a change requested
    /// over ROS): a declared name, its type and domain; a read-only parameter only keeps its
    /// start value. Returns the value in our terms.
    pub fn check(&self, name: &str, value: &ParameterValue) -> Result<Value, ParamError> {
        let spec = self
            .specs
            .iter()
            .find(|s| s.name == name)
            .ok_or_else(|| ParamError::Undeclared(name.to_string()))?;
        let v = from_ros(value).ok_or_else(|| ParamError::Unsupported(name.to_string()))?;
        let v = spec.accept(&v)?;
        if !spec.dynamic && self.start.get(name) != Some(&v) {
            return Err(ParamError::ReadOnly(name.to_string()));
        }
        Ok(v)
    }
}

fn to_ros(v: &Value) -> ParameterValue {
    match v {
        Value::Bool(b) => ParameterValue::Boolean(*b),
        Value::Integer(i) => ParameterValue::Integer(*i),
        Value::Double(x) => ParameterValue::Double(*x),
        Value::String(s) => ParameterValue::String(s.clone()),
    }
}

fn from_ros(v: &ParameterValue) -> Option<Value> {
    Some(match v {
        ParameterValue::Boolean(b) => Value::Bool(*b),
        ParameterValue::Integer(i) => Value::Integer(*i),
        ParameterValue::Double(x) => Value::Double(*x),
        ParameterValue::String(s) => Value::String(s.clone()),
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn specs() -> Vec<Spec> {
        vec![
            Spec::new("rate", Value::Double(10.0), "Hz").within(Domain::Positive),
            Spec::new("learning", Value::Bool(true), "learn").dynamic(),
            Spec::new("seed", Value::Integer(1), "seed"),
            Spec::new("mode", Value::String("a".into()), "mode").within(Domain::OneOf(&["a", "b"])),
        ]
    }

    #[test]
    fn overrides_are_typed_and_checked() {
        let mut o = BTreeMap::new();
        o.insert("rate".to_string(), Value::Integer(5));
        o.insert("nope".to_string(), Value::Integer(5));
        let t = ParamTable::new(specs(), &o).unwrap();
        assert_eq!(t.f64("rate"), Ok(5.0));
        assert_eq!(t.warnings().len(), 1);
        assert!(matches!(t.f64("seed"), Err(ParamError::Type { .. })));
        assert!(
            matches!(t.f64("sed"), Err(ParamError::Undeclared(_))),
            "a misspelt name fails"
        );
        o.insert("rate".to_string(), Value::Double(-1.0));
        assert!(matches!(
            ParamTable::new(specs(), &o),
            Err(ParamError::Domain { .. })
        ));
        o.insert("rate".to_string(), Value::Double(f64::NAN));
        assert!(matches!(
            ParamTable::new(specs(), &o),
            Err(ParamError::NotFinite { .. })
        ));
        o.insert("rate".to_string(), Value::String("x".into()));
        assert!(matches!(
            ParamTable::new(specs(), &o),
            Err(ParamError::Type { .. })
        ));
        o.remove("rate");
        o.insert("mode".to_string(), Value::String("c".into()));
        let e = ParamTable::new(specs(), &o).unwrap_err();
        assert_eq!(
            e.to_string(),
            r#"parameter mode: String("c") one of "a", "b""#
        );
    }

    #[test]
    fn changes_respect_read_only_type_and_domain() {
        let t = ParamTable::new(specs(), &BTreeMap::new()).unwrap();
        // The declarations themselves pass, read-only or not.
        for (name, v) in t.declarations() {
            t.check(&name, &v).unwrap();
        }
        assert_eq!(
            t.check("seed", &ParameterValue::Integer(3)),
            Err(ParamError::ReadOnly("seed".into()))
        );
        assert!(t.check("learning", &ParameterValue::Integer(0)).is_err());
        assert_eq!(
            t.check("learning", &ParameterValue::Boolean(false)),
            Ok(Value::Bool(false))
        );
        assert!(matches!(
            t.check("missing", &ParameterValue::Boolean(false)),
            Err(ParamError::Undeclared(_))
        ));
    }
}
