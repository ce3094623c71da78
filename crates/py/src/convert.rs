//! Conversions between Python objects and Rust values, with errors that name the argument.
//!
//! Nothing here panics on user input: every failure is a `ValueError` or `TypeError`.

use nalgebra::SVector;
use std::sync::atomic::{AtomicU64, Ordering};

use numpy::npyffi::objects::_PyArray_GET_ITEM_DATA;
use numpy::npyffi::NPY_ARRAY_WRITEABLE;
use numpy::{
    AllowTypeChange, PyArray, PyArray1, PyArray2, PyArrayLike, PyArrayMethods, PyUntypedArray,
    PyUntypedArrayMethods,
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

// Caller memory of float64 arrays is read and written in place, with no allocation and
// without numpy's borrow tracking (whose hash-map updates cost as much as the maths for a
// 3-vector): every access this crate makes to it goes through `load`/`store`, relaxed
// atomic operations (plain moves on x86-64 and aarch64), so two of these calls running at
// once on the same memory (a batch with the GIL released and a single call in another
// thread) race in value only, never in the memory model. Arrays whose data or strides are
// not 8-byte aligned are copied instead.

/// Reads the float64 at `p` (8-byte aligned, inside a live array).
#[inline(always)]
fn load(p: *const f64) -> f64 {
    // SAFETY: callers pass aligned pointers into live float64 data (see `StridedF64`).
    f64::from_bits(unsafe { AtomicU64::from_ptr(p as *mut u64) }.load(Ordering::Relaxed))
}

/// Writes `x` at `p` (8-byte aligned, inside a live writeable array).
#[inline(always)]
fn store(p: *mut f64, x: f64) {
    // SAFETY: callers pass aligned pointers into live writeable float64 data (see `OutF64`).
    unsafe { AtomicU64::from_ptr(p as *mut u64) }.store(x.to_bits(), Ordering::Relaxed)
}

/// A read-only `(rows, N)` view of float64 memory: element `(i, j)` at
/// `ptr + i * row + j * col` (strides in elements). Valid while the array it views lives
/// (the call's arguments, or a `Vec` owned next to it).
#[derive(Clone, Copy)]
pub struct StridedF64 {
    ptr: *const f64,
    rows: usize,
    row: isize,
    col: isize,
}

// SAFETY: the view is only read through `load` (atomic), while its array is kept alive by
// the call that made it (`Arm`'s batched calls wait for their helper threads before
// returning).
unsafe impl Send for StridedF64 {}
unsafe impl Sync for StridedF64 {}

impl StridedF64 {
    /// State `i` (< rows).
    #[inline(always)]
    pub fn row<const N: usize>(&self, i: usize) -> SVector<f64, N> {
        debug_assert!(i < self.rows);
        let base = self.ptr.wrapping_offset(i as isize * self.row);
        SVector::from_fn(|j, _| load(base.wrapping_offset(j as isize * self.col)))
    }

    /// Entry `j` of state `i` (`i < rows`, `j < N`).
    #[inline(always)]
    pub fn at(&self, i: usize, j: usize) -> f64 {
        debug_assert!(i < self.rows);
        load(
            self.ptr
                .wrapping_offset(i as isize * self.row + j as isize * self.col),
        )
    }

    /// The first non-finite entry, as the message
    /// `name[row, col] must be finite (got x): row <row> of the batch`.
    pub fn first_non_finite<const N: usize>(&self, name: &str) -> Option<String> {
        // A first pass that only tells whether there is one (an all-ones exponent:
        // infinite or NaN), branch-free: about a third of the instructions of the search.
        const EXP: u64 = 0x7ff0_0000_0000_0000;
        let mut any = false;
        for i in 0..self.rows {
            for j in 0..N {
                any |= self.at(i, j).to_bits() & EXP == EXP;
            }
        }
        if !any {
            return None;
        }
        (0..self.rows).find_map(|i| {
            let v = self.row::<N>(i);
            v.iter().position(|x| !x.is_finite()).map(|j| {
                format!(
                    "{name}[{i}, {j}] must be finite (got {}): row {i} of the batch",
                    v[j]
                )
            })
        })
    }

    /// Lowest and one-past-highest byte address the view touches.
    fn span<const N: usize>(&self) -> (usize, usize) {
        if self.rows == 0 || N == 0 {
            return (0, 0);
        }
        let corners = [
            (0, 0),
            (self.rows - 1, 0),
            (0, N - 1),
            (self.rows - 1, N - 1),
        ];
        let addr = |(i, j): (usize, usize)| {
            self.ptr
                .wrapping_offset(i as isize * self.row + j as isize * self.col) as usize
        };
        let lo = corners.iter().map(|&c| addr(c)).min().unwrap_or(0);
        let hi = corners.iter().map(|&c| addr(c)).max().unwrap_or(0) + 8;
        (lo, hi)
    }
}

/// A `(rows, N)` batch of states read by [`states`] (finiteness not yet checked: see
/// [`StridedF64::first_non_finite`]): a view of the caller's float64 array, or of a copy.
pub struct Rows {
    /// Number of states.
    pub rows: usize,
    view: StridedF64,
    _owned: Option<Vec<f64>>,
}

impl Rows {
    /// The states (valid while `self` lives).
    pub fn view(&self) -> StridedF64 {
        self.view
    }

    /// Whether any byte of these states lies in `[lo, hi)`.
    pub fn overlaps<const N: usize>(&self, (lo, hi): (usize, usize)) -> bool {
        if self._owned.is_some() {
            return false;
        }
        let (a, b) = self.view.span::<N>();
        a < hi && lo < b
    }
}

/// One state vector of `N` entries, or a batch of them (`(rows, N)`).
pub enum States<const N: usize> {
    /// A single state, finite.
    One(SVector<f64, N>),
    /// A batch.
    Many(Rows),
}

/// The data pointer and element strides of an aligned float64 array, if it is one.
fn aligned_f64<'py, D: numpy::ndarray::Dimension>(
    a: &Bound<'py, PyArray<f64, D>>,
) -> Option<(*mut f64, Vec<isize>)> {
    let ptr = a.data();
    if !(ptr as usize).is_multiple_of(8) {
        return None;
    }
    let mut strides = Vec::with_capacity(2);
    for &s in a.strides() {
        if s % 8 != 0 {
            return None;
        }
        strides.push(s / 8);
    }
    Some((ptr, strides))
}

/// A state vector of shape `(N,)` (finite, as [`vector`], with the same messages) or a
/// batch of shape `(rows, N)`, from any array-like. A float64 numpy array (any strides,
/// aligned) is read in place, with no allocation; other array-likes are converted (any
/// real dtype).
pub fn states<const N: usize>(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<States<N>> {
    // Fast paths: float64 numpy arrays of the right shape.
    if let Ok(a) = obj.cast::<PyArray1<f64>>() {
        if a.shape()[0] == N {
            if let Some((ptr, st)) = aligned_f64(a) {
                let view = StridedF64 {
                    ptr,
                    rows: 1,
                    row: 0,
                    col: st[0],
                };
                let v = view.row::<N>(0);
                check_finite(name, v.as_slice())?;
                return Ok(States::One(v));
            }
        }
    } else if let Ok(a) = obj.cast::<PyArray2<f64>>() {
        if a.shape()[1] == N {
            if let Some((ptr, st)) = aligned_f64(a) {
                let rows = a.shape()[0];
                return Ok(States::Many(Rows {
                    rows,
                    view: StridedF64 {
                        ptr,
                        rows,
                        row: st[0],
                        col: st[1],
                    },
                    _owned: None,
                }));
            }
        }
    }
    // Any other array-like (lists, other dtypes, unaligned arrays): converted.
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
        [rows, n] if *n == N => {
            let owned: Vec<f64> = arr.as_array().iter().copied().collect();
            Ok(States::Many(Rows {
                rows: *rows,
                view: StridedF64 {
                    ptr: owned.as_ptr(),
                    rows: *rows,
                    row: N as isize,
                    col: 1,
                },
                _owned: Some(owned),
            }))
        }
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

/// A caller's (or a new) writeable, aligned, C-contiguous float64 array, written through
/// `store` (atomic). Valid while that array lives.
#[derive(Clone, Copy)]
pub struct OutF64 {
    ptr: *mut f64,
    len: usize,
}

// SAFETY: written only through `store` (atomic) at indices < len, while the array is kept
// alive by the call that made it.
unsafe impl Send for OutF64 {}
unsafe impl Sync for OutF64 {}

impl OutF64 {
    /// Writes `data` from element `first` on (`first + data.len() <= len`).
    #[inline(always)]
    pub fn write(&self, first: usize, data: &[f64]) {
        assert!(
            first + data.len() <= self.len,
            "OutF64::write out of bounds"
        );
        for (k, &x) in data.iter().enumerate() {
            store(self.ptr.wrapping_add(first + k), x);
        }
    }

    /// Lowest and one-past-highest byte address.
    pub fn span(&self) -> (usize, usize) {
        (self.ptr as usize, self.ptr as usize + 8 * self.len)
    }
}

/// A caller's `out=` array: float64, C-contiguous, aligned, writeable, of exactly `shape`.
/// `ValueError` naming the expected shape and dtype otherwise.
pub fn out_array(obj: &Bound<'_, PyAny>, shape: &[usize]) -> PyResult<OutF64> {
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
    let Ok(a) = obj.cast::<PyArray<f64, numpy::IxDyn>>() else {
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
    let len = shape.iter().product::<usize>();
    if !a.is_c_contiguous() && len > 1 {
        return Err(value_error(format!(
            "{}, got a non-contiguous array",
            expected()
        )));
    }
    // SAFETY: `a` is a live numpy array (the GIL is held).
    let flags = unsafe { (*_PyArray_GET_ITEM_DATA(a.as_array_ptr())).flags };
    if flags & NPY_ARRAY_WRITEABLE == 0 {
        return Err(value_error(format!(
            "{}, got a read-only array",
            expected()
        )));
    }
    let ptr = a.data();
    if !(ptr as usize).is_multiple_of(8) {
        return Err(value_error(format!(
            "{}, got an unaligned array",
            expected()
        )));
    }
    Ok(OutF64 { ptr, len })
}

/// A new C-contiguous float64 array of `shape` (uninitialised: every element must be
/// written through the returned [`OutF64`] before Python sees the array).
pub fn new_out<'py>(py: Python<'py>, shape: &[usize]) -> (Bound<'py, PyAny>, OutF64) {
    // SAFETY: f64 has no invalid bit patterns to drop; the caller writes every element
    // (through `store`) before returning the array to Python.
    let a = unsafe { PyArray::<f64, numpy::IxDyn>::new(py, shape, false) };
    let out = OutF64 {
        ptr: a.data(),
        len: shape.iter().product(),
    };
    (a.into_any(), out)
}
