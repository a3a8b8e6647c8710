//! Declared ROS parameters: each node lists its parameters (name, default, description, whether
//! it may change at run time, and a check). Overrides from `-p` and params files are checked
//! at start; changes from other nodes (rclpy `set_parameters`) are refused with a reason when
//! they fail the check or the parameter is read-only, and the old value stays.

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};

use ros2_client::ParameterValue;
use thiserror::Error;

use crate::args::Value;

/// A check of a parameter's value; `Err` holds the reason.
pub type Check = fn(&Value) -> Result<(), String>;

/// One declared parameter.
#[derive(Clone, Debug)]
pub struct Spec {
    /// Name (dotted for groups).
    pub name: &'static str,
    /// Default value; its variant is the parameter's type.
    pub default: Value,
    /// What it means.
    pub description: &'static str,
    /// May be changed while the node runs.
    pub dynamic: bool,
    /// Extra check beyond the type.
    pub check: Option<Check>,
}

impl Spec {
    /// A read-only parameter.
    pub const fn new(name: &'static str, default: Value, description: &'static str) -> Self {
        Self {
            name,
            default,
            description,
            dynamic: false,
            check: None,
        }
    }

    /// Marks it changeable at run time.
    pub const fn dynamic(mut self) -> Self {
        self.dynamic = true;
        self
    }

    /// Adds a check.
    pub const fn checked(mut self, check: Check) -> Self {
        self.check = Some(check);
        self
    }

    /// Coerces `v` to this parameter's type (an integer where a double is expected is fine)
    /// and checks it.
    pub fn accept(&self, v: &Value) -> Result<Value, String> {
        let v = match (&self.default, v) {
            (Value::Double(_), Value::Integer(i)) => Value::Double(*i as f64),
            (Value::Bool(_), Value::Bool(_))
            | (Value::Integer(_), Value::Integer(_))
            | (Value::Double(_), Value::Double(_))
            | (Value::String(_), Value::String(_)) => v.clone(),
            (want, got) => {
                return Err(format!(
                    "{}: expected {}, got {got:?}",
                    self.name,
                    type_name(want)
                ))
            }
        };
        if let Value::Double(x) = v {
            if !x.is_finite() {
                return Err(format!("{}: {x} is not finite", self.name));
            }
        }
        if let Some(c) = self.check {
            c(&v).map_err(|e| format!("{}: {e}", self.name))?;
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

/// Checks: a positive number.
pub fn positive(v: &Value) -> Result<(), String> {
    match v {
        Value::Double(x) if *x > 0.0 => Ok(()),
        Value::Integer(x) if *x > 0 => Ok(()),
        _ => Err("must be > 0".into()),
    }
}

/// Checks: a number >= 0.
pub fn non_negative(v: &Value) -> Result<(), String> {
    match v {
        Value::Double(x) if *x >= 0.0 => Ok(()),
        Value::Integer(x) if *x >= 0 => Ok(()),
        _ => Err("must be >= 0".into()),
    }
}

/// The parameters every node declares: `use_sim_time` (ROS's own; a node that honours it
/// stamps its output with the latest `/clock` time instead of the wall clock).
pub fn common_specs() -> Vec<Spec> {
    vec![Spec::new(
        "use_sim_time",
        Value::Bool(false),
        "stamp output with the latest /clock (rosgraph_msgs/Clock) instead of the wall clock",
    )
    .dynamic()]
}

/// Errors in the parameters given at start.
#[derive(Debug, Error)]
#[error("parameter {0}")]
pub struct ParamError(pub String);

/// The current values of a node's parameters, shared with the parameter services.
#[derive(Clone, Debug)]
pub struct Params {
    specs: Arc<Vec<Spec>>,
    values: Arc<Mutex<BTreeMap<String, Value>>>,
}

impl Params {
    /// Defaults overridden by `overrides`. Overrides of undeclared names are returned as
    /// warnings (ROS ignores them too); ill-typed or failing values are errors.
    pub fn new(
        specs: Vec<Spec>,
        overrides: &BTreeMap<String, Value>,
    ) -> Result<(Self, Vec<String>), ParamError> {
        let mut values = BTreeMap::new();
        for s in &specs {
            values.insert(s.name.to_string(), s.default.clone());
        }
        let mut warnings = Vec::new();
        for (k, v) in overrides {
            match specs.iter().find(|s| s.name == k) {
                Some(s) => {
                    values.insert(k.clone(), s.accept(v).map_err(ParamError)?);
                }
                None => warnings.push(format!("ignoring undeclared parameter {k}")),
            }
        }
        Ok((
            Self {
                specs: Arc::new(specs),
                values: Arc::new(Mutex::new(values)),
            },
            warnings,
        ))
    }

    fn get(&self, name: &str) -> Value {
        self.values
            .lock()
            .expect("parameter lock")
            .get(name)
            .cloned()
            .unwrap_or_else(|| panic!("parameter {name} is not declared"))
    }

    /// A double parameter (panics if `name` is not a declared double: a programming error).
    pub fn f64(&self, name: &str) -> f64 {
        match self.get(name) {
            Value::Double(x) => x,
            v => panic!("parameter {name} is {v:?}, not a double"),
        }
    }

    /// An integer parameter.
    pub fn i64(&self, name: &str) -> i64 {
        match self.get(name) {
            Value::Integer(x) => x,
            v => panic!("parameter {name} is {v:?}, not an integer"),
        }
    }

    /// A bool parameter.
    pub fn bool(&self, name: &str) -> bool {
        match self.get(name) {
            Value::Bool(x) => x,
            v => panic!("parameter {name} is {v:?}, not a bool"),
        }
    }

    /// A string parameter.
    pub fn string(&self, name: &str) -> String {
        match self.get(name) {
            Value::String(x) => x,
            v => panic!("parameter {name} is {v:?}, not a string"),
        }
    }

    /// The declared parameters and their current values, for `NodeOptions`.
    pub fn declarations(&self) -> Vec<(String, ParameterValue)> {
        let values = self.values.lock().expect("parameter lock");
        values.iter().map(|(k, v)| (k.clone(), to_ros(v))).collect()
    }

    /// Validates a change requested over ROS: known, dynamic, right type, passing its check.
    pub fn validate(&self, name: &str, value: &ParameterValue) -> Result<(), String> {
        let spec = self
            .specs
            .iter()
            .find(|s| s.name == name)
            .ok_or_else(|| format!("{name} is not a parameter of this node"))?;
        let v = from_ros(value).ok_or_else(|| format!("{name}: unsupported type {value:?}"))?;
        if self.values.lock().expect("parameter lock").get(name) == Some(&v) {
            return Ok(()); // no change (also how the declarations themselves are checked)
        }
        if !spec.dynamic {
            return Err(format!(
                "{name} is read-only while the node runs; restart to change it"
            ));
        }
        let v = from_ros(value).ok_or_else(|| format!("{name}: unsupported type {value:?}"))?;
        spec.accept(&v).map(|_| ())
    }

    /// Applies a validated change.
    pub fn apply(&self, name: &str, value: &ParameterValue) -> Result<(), String> {
        self.validate(name, value)?;
        let spec = self
            .specs
            .iter()
            .find(|s| s.name == name)
            .expect("validated");
        let v = spec.accept(&from_ros(value).expect("validated"))?;
        self.values
            .lock()
            .expect("parameter lock")
            .insert(name.to_string(), v);
        Ok(())
    }

    /// The specs, for documentation.
    pub fn specs(&self) -> &[Spec] {
        &self.specs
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
            Spec::new("rate", Value::Double(10.0), "Hz").checked(positive),
            Spec::new("learning", Value::Bool(true), "learn").dynamic(),
            Spec::new("seed", Value::Integer(1), "seed"),
        ]
    }

    #[test]
    fn overrides_are_typed_and_checked() {
        let mut o = BTreeMap::new();
        o.insert("rate".to_string(), Value::Integer(5));
        o.insert("nope".to_string(), Value::Integer(5));
        let (p, warn) = Params::new(specs(), &o).unwrap();
        assert_eq!(p.f64("rate"), 5.0);
        assert_eq!(warn.len(), 1);
        o.insert("rate".to_string(), Value::Double(-1.0));
        assert!(Params::new(specs(), &o).is_err());
        o.insert("rate".to_string(), Value::String("x".into()));
        assert!(Params::new(specs(), &o).is_err());
    }

    #[test]
    fn runtime_changes_respect_dynamic_and_type() {
        let (p, _) = Params::new(specs(), &BTreeMap::new()).unwrap();
        assert!(p.apply("seed", &ParameterValue::Integer(3)).is_err());
        assert_eq!(p.i64("seed"), 1);
        assert!(p.apply("learning", &ParameterValue::Integer(0)).is_err());
        assert!(p.bool("learning"));
        p.apply("learning", &ParameterValue::Boolean(false))
            .unwrap();
        assert!(!p.bool("learning"));
        assert!(p
            .validate("missing", &ParameterValue::Boolean(false))
            .is_err());
    }
}
