//! Python objects ↔ `serde_json::Value`: how parameter structs, calibrations, simulator
//! configs and reports cross the boundary (the library structs are all serde).

use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use serde_json::{Map, Number, Value};

/// A Python value (None, bool, int, float, str, sequence, mapping, NumPy array or scalar) as
/// JSON. `what` names it in errors.
pub fn to_json(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Value> {
    if obj.is_none() {
        return Ok(Value::Null);
    }
    if obj.is_instance_of::<PyBool>() {
        return Ok(Value::Bool(obj.extract::<bool>()?));
    }
    if obj.is_instance_of::<PyInt>() {
        if let Ok(v) = obj.extract::<i64>() {
            return Ok(Value::Number(v.into()));
        }
        if let Ok(v) = obj.extract::<u64>() {
            return Ok(Value::Number(v.into()));
        }
    }
    if obj.is_instance_of::<PyFloat>() {
        return float(obj.extract::<f64>()?, what);
    }
    if obj.is_instance_of::<PyString>() {
        return Ok(Value::String(obj.extract::<String>()?));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        let mut m = Map::new();
        for (k, v) in d.iter() {
            let key: String = k.extract().map_err(|_| {
                PyTypeError::new_err(format!("{what}: keys must be strings, found {k}"))
            })?;
            let item = to_json(&v, &format!("{what}.{key}"))?;
            m.insert(key, item);
        }
        return Ok(Value::Object(m));
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let mut out = Vec::new();
        for (i, v) in obj.try_iter()?.enumerate() {
            out.push(to_json(&v?, &format!("{what}[{i}]"))?);
        }
        return Ok(Value::Array(out));
    }
    // NumPy arrays and scalars: through their plain Python form.
    if obj.hasattr("tolist")? {
        let plain = obj.call_method0("tolist")?;
        if !plain.is(obj) {
            return to_json(&plain, what);
        }
    }
    // Other objects with a dict form (kneel's own parameter and calibration classes).
    if obj.hasattr("to_dict")? {
        return to_json(&obj.call_method0("to_dict")?, what);
    }
    if let Ok(v) = obj.extract::<f64>() {
        return float(v, what);
    }
    Err(PyTypeError::new_err(format!(
        "{what}: cannot use a value of type {}",
        obj.get_type().name()?
    )))
}

fn float(v: f64, what: &str) -> PyResult<Value> {
    Number::from_f64(v).map(Value::Number).ok_or_else(|| {
        crate::errors::ParameterError::new_err(format!(
            "{what}: expected a finite number, found {v}"
        ))
    })
}

/// JSON as plain Python objects (dict, list, float, int, str, bool, None).
pub fn to_py<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => PyBool::new(py, *b).to_owned().into_any(),
        Value::Number(n) => {
            if let Some(i) = n.as_i64() {
                i.into_pyobject(py)?.into_any()
            } else if let Some(u) = n.as_u64() {
                u.into_pyobject(py)?.into_any()
            } else {
                n.as_f64().unwrap_or(f64::NAN).into_pyobject(py)?.into_any()
            }
        }
        Value::String(s) => PyString::new(py, s).into_any(),
        Value::Array(a) => {
            let l = PyList::empty(py);
            for x in a {
                l.append(to_py(py, x)?)?;
            }
            l.into_any()
        }
        Value::Object(m) => {
            let d = PyDict::new(py);
            for (k, x) in m {
                d.set_item(k, to_py(py, x)?)?;
            }
            d.into_any()
        }
    })
}

/// A serde struct as a Python dict.
pub fn struct_to_py<'py, T: serde::Serialize>(
    py: Python<'py>,
    v: &T,
) -> PyResult<Bound<'py, PyAny>> {
    let j = serde_json::to_value(v).map_err(|e| PyTypeError::new_err(e.to_string()))?;
    to_py(py, &j)
}

/// Overlay `over` onto `base`: objects merge key by key (recursively), anything else replaces.
pub fn merge(base: &mut Value, over: Value) {
    match (base, over) {
        (Value::Object(b), Value::Object(o)) => {
            for (k, v) in o {
                match b.get_mut(&k) {
                    Some(slot) if slot.is_object() && v.is_object() => merge(slot, v),
                    _ => {
                        b.insert(k, v);
                    }
                }
            }
        }
        (b, o) => *b = o,
    }
}

/// A serde struct built from its defaults overlaid with a Python mapping (or an object with
/// `to_dict()`) and keyword overrides. Unknown keys and wrong types are errors from serde
/// (the structs deny unknown fields), raised as `ParameterError`.
pub fn build<T>(
    default: &T,
    obj: Option<&Bound<'_, PyAny>>,
    overrides: Option<&Bound<'_, PyDict>>,
    what: &str,
) -> PyResult<T>
where
    T: serde::Serialize + serde::de::DeserializeOwned,
{
    let base = serde_json::to_value(default).map_err(|e| PyTypeError::new_err(e.to_string()))?;
    let mut v = base.clone();
    let mut given = Map::new();
    for src in [obj.cloned(), overrides.map(|o| o.clone().into_any())]
        .into_iter()
        .flatten()
    {
        if src.is_none() {
            continue;
        }
        match to_json(&src, what)? {
            Value::Object(m) => given.extend(m),
            _ => {
                return Err(PyTypeError::new_err(format!(
                    "{what}: expected a mapping of names to values, found {}",
                    src.get_type().name()?
                )));
            }
        }
    }
    merge(&mut v, Value::Object(given.clone()));
    serde_json::from_value(v).map_err(|e| {
        // serde's message for a bad value does not say which key held it: find the key.
        let key = given.iter().find_map(|(k, x)| {
            let mut one = base.clone();
            merge(
                &mut one,
                Value::Object(Map::from_iter([(k.clone(), x.clone())])),
            );
            serde_json::from_value::<T>(one).is_err().then(|| k.clone())
        });
        match key {
            Some(k) if !e.to_string().contains(&format!("`{k}`")) => {
                crate::errors::ParameterError::new_err(format!("{what}: `{k}`: {e}"))
            }
            _ => crate::errors::ParameterError::new_err(format!("{what}: {e}")),
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn merge_overlays_nested_objects_and_replaces_the_rest() {
        let mut base = serde_json::json!({"a": 1, "b": {"c": 2, "d": 3}, "e": [1, 2]});
        merge(
            &mut base,
            serde_json::json!({"b": {"c": 20}, "e": [5], "f": "new"}),
        );
        assert_eq!(
            base,
            serde_json::json!({"a": 1, "b": {"c": 20, "d": 3}, "e": [5], "f": "new"})
        );
        let mut scalar = serde_json::json!({"a": {"x": 1}});
        merge(&mut scalar, serde_json::json!({"a": 2}));
        assert_eq!(scalar, serde_json::json!({"a": 2}));
    }
}
