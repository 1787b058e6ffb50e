//! The environment's keyword arguments: converted to the YAML value a suite's `env:` would hold
//! and deserialised through the same [`EnvConfig`] (with its `deserialize_with` checks and
//! [`EnvConfig::check`]), so that a bad option is refused with the suite's message, naming the
//! option.

use mecbench_sdk::env::EnvKind;
use mecbench_sdk::{EnvConfig, Scheduler};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use serde_yaml::{Mapping, Number, Value};
use std::sync::Arc;

/// The options that are not the environment's: the scheduler is a method's in a suite.
pub const SCHEDULER: &str = "scheduler";

/// Options of `EnvConfig` that the UAV-MEC environment does not take.
const NOT_UAV_MEC: [&str; 2] = ["kind", "pendulum_objectives"];

/// A parsed set of options: the configuration as given (unresolved, the preset's departures
/// still `None` where left out) and the scheduler.
#[derive(Clone)]
pub struct Options {
    /// The environment.
    pub env: EnvConfig,
    /// The UAV queue's scheduler (`fcfs` when not given).
    pub scheduler: Arc<dyn Scheduler>,
}

/// `ValueError: option `KEY`: MESSAGE`.
fn option_error(key: &str, msg: impl std::fmt::Display) -> PyErr {
    if key.is_empty() || key == "." {
        PyValueError::new_err(format!("mecbench: {msg}"))
    } else {
        PyValueError::new_err(format!("mecbench: option `{key}`: {msg}"))
    }
}

/// A Python value as YAML: bool, int, float, str, None, list or tuple, dict with str keys (and
/// numpy scalars through `__index__` / `__float__`). `path` names the option in errors.
fn to_yaml(v: &Bound<'_, PyAny>, path: &str) -> PyResult<Value> {
    if v.is_none() {
        return Ok(Value::Null);
    }
    if let Ok(b) = v.cast::<PyBool>() {
        return Ok(Value::Bool(b.is_true()));
    }
    if v.is_instance_of::<PyInt>() {
        if let Ok(i) = v.extract::<i64>() {
            return Ok(Value::Number(Number::from(i)));
        }
        if let Ok(u) = v.extract::<u64>() {
            return Ok(Value::Number(Number::from(u)));
        }
        return Err(option_error(path, format!("{v} does not fit in 64 bits")));
    }
    if let Ok(f) = v.cast::<PyFloat>() {
        return Ok(Value::Number(Number::from(f.value())));
    }
    if let Ok(s) = v.cast::<PyString>() {
        return Ok(Value::String(s.to_str()?.to_string()));
    }
    if let Ok(d) = v.cast::<PyDict>() {
        let mut m = Mapping::new();
        for (k, x) in d.iter() {
            let k: String = k.extract().map_err(|_| {
                PyTypeError::new_err(format!("mecbench: option `{path}`: keys must be strings"))
            })?;
            let sub = if path.is_empty() {
                k.clone()
            } else {
                format!("{path}.{k}")
            };
            m.insert(Value::String(k), to_yaml(&x, &sub)?);
        }
        return Ok(Value::Mapping(m));
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let mut out = Vec::new();
        for (i, x) in v.try_iter()?.enumerate() {
            out.push(to_yaml(&x?, &format!("{path}[{i}]"))?);
        }
        return Ok(Value::Sequence(out));
    }
    // numpy scalars and other numbers.
    if v.hasattr("__index__")? {
        if let Ok(i) = v.extract::<i64>() {
            return Ok(Value::Number(Number::from(i)));
        }
    }
    if v.hasattr("__float__")? {
        if let Ok(f) = v.extract::<f64>() {
            return Ok(Value::Number(Number::from(f)));
        }
    }
    Err(PyTypeError::new_err(format!(
        "mecbench: option `{path}`: cannot take a {} (give a bool, number, string, list or dict)",
        v.get_type().name()?
    )))
}

/// The message of a serde error without the position suffix YAML adds (there is no file here).
fn strip_position(msg: &str) -> String {
    match msg.find(" at line ") {
        Some(i) => msg[..i].to_string(),
        None => msg.to_string(),
    }
}

/// Deserialises `value` as `T` through serde_path_to_error; the error names `prefix.PATH`.
fn parse<T: serde::de::DeserializeOwned>(value: Value, prefix: &str) -> PyResult<T> {
    serde_path_to_error::deserialize::<_, T>(value).map_err(|e| {
        let p = e.path().to_string();
        let key = match (prefix.is_empty(), p == ".") {
            (true, _) => p,
            (false, true) => prefix.to_string(),
            (false, false) => format!("{prefix}.{p}"),
        };
        option_error(&key, strip_position(&e.inner().to_string()))
    })
}

/// Parses the keyword arguments of the environment: every field of a suite's `env:` (but
/// `kind` and `pendulum_objectives`) and `scheduler` (a tag such as `"sa"`, or a dict such as
/// `{"kind": "sa", "cooling": 0.9}`, as a method's `scheduler:`).
pub fn parse_options(kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<Options> {
    // The schedulers register themselves only where their crate is linked.
    let _ = mecbench_schedulers::Fcfs {};
    let mut env = Mapping::new();
    let mut scheduler = Value::Mapping(Mapping::from_iter([(
        Value::String("kind".into()),
        Value::String("fcfs".into()),
    )]));
    if let Some(kw) = kwargs {
        for (k, v) in kw.iter() {
            let k: String = k.extract()?;
            if NOT_UAV_MEC.contains(&k.as_str()) {
                return Err(option_error(
                    &k,
                    "is not an option of the UAV-MEC environment (it selects or configures \
                     the harness's Pendulum)",
                ));
            }
            if k == SCHEDULER {
                scheduler = match to_yaml(&v, SCHEDULER)? {
                    Value::String(tag) => Value::Mapping(Mapping::from_iter([(
                        Value::String("kind".into()),
                        Value::String(tag),
                    )])),
                    other => other,
                };
            } else {
                let y = to_yaml(&v, &k)?;
                env.insert(Value::String(k), y);
            }
        }
    }
    let cfg: EnvConfig = parse(Value::Mapping(env), "")?;
    cfg.check().map_err(|(k, m)| option_error(&k, m))?;
    debug_assert_eq!(cfg.kind, EnvKind::UavMec);
    if cfg.act_dim() != 3 {
        // The Python spaces and `run_slot` take the 3-value actions; `gd-score`'s N + 2 are
        // not wired through them yet.
        return Err(option_error(
            "action",
            "`gd-score` is not available from Python (its action has a score per GD); use              `polar`, `velocity` or `gd-speed`",
        ));
    }
    let scheduler: Box<dyn Scheduler> = parse(scheduler, SCHEDULER)?;
    Ok(Options {
        env: cfg,
        scheduler: Arc::from(scheduler),
    })
}
