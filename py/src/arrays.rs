//! numpy arrays as the Rust side may read them.

use numpy::ndarray::Dimension;
use numpy::{
    Element, PyArray, PyArrayDescrMethods, PyArrayMethods, PyReadonlyArray, PyUntypedArray,
    PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// The argument `name` as a read-only, aligned numpy array of `T` with `D`'s dimensions; every
/// array argument of the bindings goes through here, so every fault names its argument.
///
/// An array of `T` is taken as it is (an unaligned one as its aligned copy). An array numpy
/// casts to `T` without loss (float32 to float64, uint16 to uint64) is converted, and so is an
/// integer array for an integer `T` when all its values fit `T` (int64 labels for uint8).
/// Anything else is a `TypeError` naming the argument and the dtype expected ("labels:
/// expected a uint8 array, got float64"), or a `ValueError` for integers that do not fit.
pub(crate) fn array<'py, T: Element, D: Dimension>(
    obj: &Bound<'py, PyAny>,
    name: &str,
) -> PyResult<PyReadonlyArray<'py, T, D>> {
    let py = obj.py();
    let want = numpy::dtype::<T>(py);
    let Ok(untyped) = obj.cast::<PyUntypedArray>() else {
        return Err(PyTypeError::new_err(format!(
            "{name}: expected a numpy array of {want}, got {}",
            obj.get_type().name()?
        )));
    };
    if let Some(ndim) = D::NDIM
        && untyped.ndim() != ndim
    {
        return Err(PyTypeError::new_err(format!(
            "{name}: expected a {ndim}-D array, got {}-D (shape {:?})",
            untyped.ndim(),
            untyped.shape()
        )));
    }
    let have = untyped.dtype();
    let typed = if have.is_equiv_to(&want) {
        obj.clone()
    } else {
        convert(untyped, &have, &want, name)?
    };
    let a = typed.cast_into::<PyArray<T, D>>()?.try_readonly()?;
    aligned(a)
}

/// `a` as an array of `want`, when that loses nothing.
fn convert<'py>(
    a: &Bound<'py, PyUntypedArray>,
    have: &Bound<'py, numpy::PyArrayDescr>,
    want: &Bound<'py, numpy::PyArrayDescr>,
    name: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let py = a.py();
    let np = py.import("numpy")?;
    let kw = PyDict::new(py);
    kw.set_item("casting", "safe")?;
    let safe: bool = np
        .getattr("can_cast")?
        .call((have, want), Some(&kw))?
        .extract()?;
    let integers = |d: &Bound<'py, numpy::PyArrayDescr>| matches!(d.kind(), b'i' | b'u');
    let narrowing = !safe && integers(have) && integers(want);
    if !safe && !narrowing {
        return Err(PyTypeError::new_err(format!(
            "{name}: expected a {want} array, got {have}"
        )));
    }
    if narrowing && !a.is_empty() {
        // Integers to a narrower integer type: only values it holds (a cast would wrap them).
        let info = np.getattr("iinfo")?.call1((want,))?;
        let (lo, hi): (i128, i128) = (
            info.getattr("min")?.extract()?,
            info.getattr("max")?.extract()?,
        );
        let min: i128 = a.call_method0("min")?.extract()?;
        let max: i128 = a.call_method0("max")?.extract()?;
        if min < lo || max > hi {
            let bad = if min < lo { min } else { max };
            return Err(PyValueError::new_err(format!(
                "{name}: values must fit {want} ({lo} to {hi}), got {bad}"
            )));
        }
    }
    a.call_method1("astype", (want,))
}

/// `a`, or an aligned copy of it. numpy hands out unaligned arrays (a view at an odd byte
/// offset, a field of a packed record array), which ndarray refuses to read (a panic) and a
/// raw read would read wrongly; numpy's own copy is aligned and C-contiguous.
pub(crate) fn aligned<'py, T: Element, D: Dimension>(
    a: PyReadonlyArray<'py, T, D>,
) -> PyResult<PyReadonlyArray<'py, T, D>> {
    if a.is_aligned() {
        return Ok(a);
    }
    let copy = a.as_any().call_method0("copy")?;
    Ok(copy.cast_into::<PyArray<T, D>>()?.readonly())
}
