//! Conversions between Python objects and Rust values, with errors that name the argument.
//!
//! Nothing here panics on user input: every failure is a `ValueError` or `TypeError`.

use nalgebra::SVector;
use numpy::{
    AllowTypeChange, BorrowError, PyArray, PyArray1, PyArray2, PyArrayLike, PyArrayMethods,
    PyReadonlyArray2, PyReadwriteArray, PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

/// A `ValueError` with `msg`.
pub fn value_error(msg: impl Into<String>) -> PyErr {
    PyValueError::new_err(msg.into())
}

/// A float vector of exactly `N` finite entries from any array-like (list, tuple, numpy
/// array of any real dtype). `name` is used in the error message.
pub fn vector<const N: usize>(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<SVector<f64, N>> {
    let v = vector_any::<N>(name, obj)?;
    if let Some((i, x)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
        return Err(value_error(format!("{name}[{i}] must be finite (got {x})")));
    }
    Ok(v)
}

/// Like [`vector`] but non-finite entries are passed through (measurements: the core's
/// fault logic is the one to judge them).
pub fn vector_any<const N: usize>(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<SVector<f64, N>> {
    let arr: PyArrayLike<'_, f64, numpy::IxDyn, AllowTypeChange> =
        obj.extract().map_err(|e: PyErr| {
            PyTypeError::new_err(format!(
                "{name} must be an array-like of {N} floats ({})",
                e.value(obj.py())
            ))
        })?;
    let shape = arr.shape().to_vec();
    if shape != [N] {
        return Err(value_error(format!(
            "{name} must have shape ({N},), got {}",
            shape_str(&shape)
        )));
    }
    let mut v = SVector::<f64, N>::zeros();
    for (i, x) in arr.as_array().iter().enumerate() {
        v[i] = *x;
    }
    Ok(v)
}

/// `(2, 3)`-style shape text.
pub fn shape_str(shape: &[usize]) -> String {
    match shape {
        [] => "()".to_string(),
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(|n| n.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// A Python value as a TOML value (`None` is omitted: every optional field of a config
/// defaults to none). `path` names the key in errors.
pub fn py_to_toml(obj: &Bound<'_, PyAny>, path: &str) -> PyResult<Option<toml::Value>> {
    if obj.is_none() {
        return Ok(None);
    }
    if obj.is_instance_of::<PyBool>() {
        return Ok(Some(toml::Value::Boolean(obj.extract()?)));
    }
    if obj.is_instance_of::<PyInt>() {
        let v: i64 = obj.extract().map_err(|_| {
            value_error(format!("config: {path}: integer out of range (got {obj})"))
        })?;
        return Ok(Some(toml::Value::Integer(v)));
    }
    if obj.is_instance_of::<PyFloat>() {
        return Ok(Some(toml::Value::Float(obj.extract()?)));
    }
    if obj.is_instance_of::<PyString>() {
        return Ok(Some(toml::Value::String(obj.extract()?)));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        return Ok(Some(toml::Value::Table(dict_to_toml(d, path)?)));
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let mut out = Vec::new();
        for (i, item) in obj.try_iter()?.enumerate() {
            let item = item?;
            let p = format!("{path}[{i}]");
            match py_to_toml(&item, &p)? {
                Some(v) => out.push(v),
                None => return Err(value_error(format!("config: {p}: None in a list"))),
            }
        }
        return Ok(Some(toml::Value::Array(out)));
    }
    // numpy scalars and other number-likes.
    let is_integer_like = obj.hasattr("__index__").unwrap_or(false);
    if is_integer_like {
        if let Ok(v) = obj.extract::<i64>() {
            return Ok(Some(toml::Value::Integer(v)));
        }
    }
    if let Ok(v) = obj.extract::<f64>() {
        return Ok(Some(toml::Value::Float(v)));
    }
    let ty = obj
        .get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "?".to_string());
    Err(PyTypeError::new_err(format!(
        "config: {path}: unsupported value of type {ty}"
    )))
}

/// A dict with string keys as a TOML table.
pub fn dict_to_toml(d: &Bound<'_, PyDict>, path: &str) -> PyResult<toml::Table> {
    let mut t = toml::Table::new();
    for (k, v) in d.iter() {
        let key: String = k.extract().map_err(|_| {
            PyTypeError::new_err(format!("config: {path}: keys must be strings (got {k})"))
        })?;
        let p = if path.is_empty() {
            key.clone()
        } else {
            format!("{path}.{key}")
        };
        if let Some(v) = py_to_toml(&v, &p)? {
            t.insert(key, v);
        }
    }
    Ok(t)
}

/// A TOML value as a Python object (tables as dicts).
pub fn toml_to_py<'py>(py: Python<'py>, v: &toml::Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        toml::Value::String(s) => s.into_pyobject(py)?.into_any(),
        toml::Value::Integer(i) => i.into_pyobject(py)?.into_any(),
        toml::Value::Float(f) => f.into_pyobject(py)?.into_any(),
        toml::Value::Boolean(b) => b.into_pyobject(py)?.to_owned().into_any(),
        toml::Value::Datetime(d) => d.to_string().into_pyobject(py)?.into_any(),
        toml::Value::Array(a) => {
            let l = PyList::empty(py);
            for x in a {
                l.append(toml_to_py(py, x)?)?;
            }
            l.into_any()
        }
        toml::Value::Table(t) => table_to_py(py, t)?.into_any(),
    })
}

/// A TOML table as a dict.
pub fn table_to_py<'py>(py: Python<'py>, t: &toml::Table) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (k, v) in t {
        d.set_item(k, toml_to_py(py, v)?)?;
    }
    Ok(d)
}

/// Reads float fields from an optional dict into `fields` (name, slot); unknown keys and
/// non-numbers are errors naming `what`.
pub fn read_float_fields(
    what: &str,
    d: Option<&Bound<'_, PyDict>>,
    fields: &mut [(&str, &mut f64)],
) -> PyResult<()> {
    let Some(d) = d else { return Ok(()) };
    for (k, v) in d.iter() {
        let key: String = k
            .extract()
            .map_err(|_| PyTypeError::new_err(format!("{what}: keys must be strings")))?;
        let Some((_, slot)) = fields.iter_mut().find(|(n, _)| *n == key) else {
            let names: Vec<&str> = fields.iter().map(|(n, _)| *n).collect();
            return Err(value_error(format!(
                "{what}: unknown key {key:?} (expected {})",
                names.join(", ")
            )));
        };
        **slot = v.extract::<f64>().map_err(|_| {
            PyTypeError::new_err(format!("{what}.{key} must be a number (got {v})"))
        })?;
    }
    Ok(())
}

/// `name[i] must be finite (got x)` for the first non-finite entry of a state vector.
fn check_finite(name: &str, v: &[f64]) -> PyResult<()> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(value_error(format!(
            "{name}[{i}] must be finite (got {})",
            v[i]
        ))),
        None => Ok(()),
    }
}

/// The data of a `(rows, N)` batch of states, row-major: borrowed in place from a
/// C-contiguous float64 array, or a copy of any other array-like.
pub enum RowsData<'py> {
    /// A read borrow of the caller's array (released on drop).
    Borrowed(PyReadonlyArray2<'py, f64>),
    /// A row-major copy.
    Owned(Vec<f64>),
}

/// A `(rows, N)` batch of states read by [`states`] (finiteness not yet checked: see
/// [`first_non_finite_row`]).
pub struct Rows<'py> {
    /// Number of states.
    pub rows: usize,
    /// Their entries.
    pub data: RowsData<'py>,
}

impl Rows<'_> {
    /// The entries, row-major (`rows * N` of them).
    pub fn as_slice(&self) -> &[f64] {
        match &self.data {
            // Constructed only for a C-contiguous array, whose slice is its rows in order.
            RowsData::Borrowed(a) => a.as_slice().unwrap_or(&[]),
            RowsData::Owned(v) => v,
        }
    }
}

/// One state vector of `N` entries, or a batch of them (`(rows, N)`).
pub enum States<'py, const N: usize> {
    /// A single state, finite.
    One(SVector<f64, N>),
    /// A batch.
    Many(Rows<'py>),
}

/// A state vector of shape `(N,)` (finite, as [`vector`], with the same messages) or a
/// batch of shape `(rows, N)`, from any array-like. A C-contiguous float64 numpy array is
/// read in place, with no allocation; other array-likes are converted (any real dtype).
pub fn states<'py, const N: usize>(
    name: &str,
    obj: &Bound<'py, PyAny>,
) -> PyResult<States<'py, N>> {
    // Fast paths: float64 numpy arrays of the right shape.
    if let Ok(a) = obj.cast::<PyArray1<f64>>() {
        if let Ok(r) = a.try_readonly() {
            if let Ok(s) = r.as_slice() {
                if s.len() == N {
                    check_finite(name, s)?;
                    return Ok(States::One(SVector::from_column_slice(s)));
                }
            }
        }
    } else if let Ok(a) = obj.cast::<PyArray2<f64>>() {
        if a.is_c_contiguous() && a.shape()[1] == N {
            if let Ok(r) = a.try_readonly() {
                return Ok(States::Many(Rows {
                    rows: a.shape()[0],
                    data: RowsData::Borrowed(r),
                }));
            }
        }
    }
    // Any other array-like (lists, other dtypes, strided views): converted.
    let arr: PyArrayLike<'_, f64, numpy::IxDyn, AllowTypeChange> =
        obj.extract().map_err(|e: PyErr| {
            PyTypeError::new_err(format!(
                "{name} must be an array-like of {N} floats ({})",
                e.value(obj.py())
            ))
        })?;
    let shape = arr.shape().to_vec();
    match shape.as_slice() {
        [n] if *n == N => {
            let mut v = SVector::<f64, N>::zeros();
            for (i, x) in arr.as_array().iter().enumerate() {
                v[i] = *x;
            }
            check_finite(name, v.as_slice())?;
            Ok(States::One(v))
        }
        [rows, n] if *n == N => Ok(States::Many(Rows {
            rows: *rows,
            data: RowsData::Owned(arr.as_array().iter().copied().collect()),
        })),
        [_, _] => Err(value_error(format!(
            "{name} must have shape (N, {N}) for a batch of N states, got {}",
            shape_str(&shape)
        ))),
        _ => Err(value_error(format!(
            "{name} must have shape ({N},), got {} (or (N, {N}) for a batch of N states)",
            shape_str(&shape)
        ))),
    }
}

/// The first non-finite entry of a row-major batch of `width`-wide rows, as the message
/// `name[row, col] must be finite (got x): row <row> of the batch`.
pub fn first_non_finite_row(name: &str, data: &[f64], width: usize) -> Option<String> {
    let k = data.iter().position(|x| !x.is_finite())?;
    let (row, col) = (k / width.max(1), k % width.max(1));
    Some(format!(
        "{name}[{row}, {col}] must be finite (got {}): row {row} of the batch",
        data[k]
    ))
}

/// A caller's `out=` array: float64, C-contiguous, writeable, of exactly `shape`,
/// borrowed for writing. `ValueError` naming the expected shape and dtype otherwise.
pub fn out_array<'py, D: numpy::ndarray::Dimension>(
    obj: &Bound<'py, PyAny>,
    shape: &[usize],
) -> PyResult<PyReadwriteArray<'py, f64, D>> {
    let expected = || {
        format!(
            "out must be a writeable C-contiguous float64 numpy array of shape {}",
            shape_str(shape)
        )
    };
    let Ok(untyped) = obj.cast::<PyUntypedArray>() else {
        let ty = obj
            .get_type()
            .name()
            .map(|n| n.to_string())
            .unwrap_or_else(|_| "?".to_string());
        return Err(value_error(format!("{}, got {ty}", expected())));
    };
    let Ok(a) = obj.cast::<PyArray<f64, D>>() else {
        return Err(value_error(format!(
            "{}, got dtype {} and shape {}",
            expected(),
            untyped.dtype(),
            shape_str(untyped.shape())
        )));
    };
    if a.shape() != shape {
        return Err(value_error(format!(
            "{}, got shape {}",
            expected(),
            shape_str(a.shape())
        )));
    }
    if !a.is_c_contiguous() {
        return Err(value_error(format!(
            "{}, got a non-contiguous array",
            expected()
        )));
    }
    a.try_readwrite().map_err(|e| match e {
        BorrowError::NotWriteable => value_error(format!("{}, got a read-only array", expected())),
        _ => value_error(format!(
            "{}, got an array that shares memory with an input (or is borrowed elsewhere)",
            expected()
        )),
    })
}
