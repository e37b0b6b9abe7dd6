//! NumPy arrays in and out: shapes `(n,)` or a batch `(B, n)`, float64, finite values, `out=`
//! buffers, gravity and external wrenches. Inputs are copied into Rust vectors (so a batch can
//! run with the GIL released while Python threads touch the arrays); errors are `ValueError`s
//! naming the argument (and the entry and joint of a non-finite value).

use numpy::{AllowTypeChange, PyArrayDyn, PyArrayLikeDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString, PyTuple};

use fgdyn_model::{Robot, WrenchFrame};
use fgdyn_spatial::{Vec3, Wrench};

/// One array argument: `n` values per state, one state (`rows = None`, shape `(n,)`) or
/// `rows` states (shape `(rows, n)`).
pub struct Arg {
    pub data: Vec<f64>,
    pub rows: Option<usize>,
    pub n: usize,
}

impl Arg {
    /// The values of state `k` (a 1-D argument is the same for every state).
    pub fn row(&self, k: usize) -> &[f64] {
        match self.rows {
            None => &self.data[..self.n],
            Some(_) => &self.data[k * self.n..(k + 1) * self.n],
        }
    }
}

/// Reads `obj` as float64 values of shape `(n,)` or `(B, n)` (lists and other dtypes are
/// converted by NumPy).
pub fn read(obj: &Bound<'_, PyAny>, name: &str, n: usize) -> PyResult<Arg> {
    let arr: PyArrayLikeDyn<'_, f64, AllowTypeChange> = obj.extract().map_err(|_| {
        PyTypeError::new_err(format!(
            "{name}: expected an array of numbers (float64) of shape ({n},) or (B, {n}), got {}",
            type_name(obj)
        ))
    })?;
    let view = arr.as_array();
    let shape = view.shape().to_vec();
    let rows = match shape.as_slice() {
        [m] if *m == n => None,
        [b, m] if *m == n => Some(*b),
        _ => {
            return Err(PyValueError::new_err(format!(
                "{name}: expected shape ({n},) or (B, {n}) (the robot has {n} joints), got {:?}",
                shape
            )))
        }
    };
    // One copy: a memcpy for C-contiguous arrays (the usual case), else element by element.
    // (as_slice also accepts Fortran order, whose memory order is not the logical one.)
    let data: Vec<f64> = match arr.as_slice() {
        Ok(s) if arr.is_c_contiguous() => s.to_vec(),
        _ => view.iter().copied().collect(),
    };
    Ok(Arg { data, rows, n })
}

/// Checks that the entries of `arg` in the columns where `cols[j]` holds are finite, naming the
/// entry and its joint (`names`: the joint of every column).
pub fn check_finite(
    arg: &Arg,
    name: &str,
    names: &[String],
    cols: Option<&[bool]>,
) -> PyResult<()> {
    let n = arg.n;
    // Fast path: one pass summing 0·x (NaN for a non-finite x).
    if arg.data.iter().fold(0.0, |s, x| s + 0.0 * x) == 0.0 {
        return Ok(());
    }
    for (i, x) in arg.data.iter().enumerate() {
        let j = i % n;
        if !x.is_finite() && cols.is_none_or(|c| c[j]) {
            let at = match arg.rows {
                None => format!("{name}[{j}]"),
                Some(_) => format!("{name}[{}, {j}]", i / n),
            };
            return Err(PyValueError::new_err(format!(
                "{at} (joint \"{}\") is not finite: {x}",
                names[j]
            )));
        }
    }
    Ok(())
}

/// The batch size of several arguments: `None` if every one is 1-D, else the common `B` (1-D
/// arguments are used for every state).
pub fn batch_of(args: &[(&Arg, &str)]) -> PyResult<Option<usize>> {
    let mut b: Option<(usize, &str)> = None;
    for (a, name) in args {
        if let Some(r) = a.rows {
            match b {
                None => b = Some((r, name)),
                Some((r0, n0)) if r0 != r => {
                    return Err(PyValueError::new_err(format!(
                        "{name}: {r} states but {n0} has {r0}: batches must have the same length"
                    )))
                }
                _ => {}
            }
        }
    }
    Ok(b.map(|(r, _)| r))
}

/// Gravity in the world frame: `None` gives (0, 0, −9.81).
pub fn gravity(obj: Option<&Bound<'_, PyAny>>) -> PyResult<Vec3> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok(Vec3::new(0.0, 0.0, -9.81));
    };
    let v: Vec<f64> = obj
        .extract::<PyArrayLikeDyn<'_, f64, AllowTypeChange>>()
        .ok()
        .filter(|a| a.shape() == [3])
        .map(|a| a.as_array().iter().copied().collect())
        .ok_or_else(|| {
            PyValueError::new_err(format!(
                "gravity: expected 3 numbers (world frame, m/s²), got {}",
                type_name(obj)
            ))
        })?;
    if let Some(x) = v.iter().find(|x| !x.is_finite()) {
        return Err(PyValueError::new_err(format!("gravity is not finite: {x}")));
    }
    Ok(Vec3::new(v[0], v[1], v[2]))
}

/// External wrenches of a call: per link, `(B or 1)` wrenches in the core's order with their
/// frame.
pub struct Wrenches {
    items: Vec<(String, WrenchFrame, Arg)>,
}

/// `[f; m]` (the interface's order, Pinocchio's) to the core's `[m; f]`.
pub fn wrench(fm: &[f64]) -> Wrench {
    Wrench::new(fm[3], fm[4], fm[5], fm[0], fm[1], fm[2])
}

impl Wrenches {
    /// `external_wrenches`: a dict `{link: wrench}` with each wrench `[fx, fy, fz, mx, my, mz]`
    /// of shape `(6,)` or `(B, 6)`, about the link origin in link axes, or a pair `(wrench,
    /// "world")` for one about the world origin in world axes.
    pub fn read(obj: Option<&Bound<'_, PyAny>>, robot: &Robot) -> PyResult<Option<Wrenches>> {
        let Some(obj) = obj.filter(|o| !o.is_none()) else {
            return Ok(None);
        };
        let dict = obj.cast::<PyDict>().map_err(|_| {
            PyTypeError::new_err(format!(
                "external_wrenches: expected a dict {{link name: [fx, fy, fz, mx, my, mz]}}, got {}",
                type_name(obj)
            ))
        })?;
        let mut items = Vec::new();
        for (key, value) in dict.iter() {
            let link: String = key.extract().map_err(|_| {
                PyTypeError::new_err("external_wrenches: the keys must be link names (str)")
            })?;
            let what = format!("external_wrenches[{link:?}]");
            robot.link(&link).map_err(|e| {
                let links: Vec<&str> = robot.links.iter().map(|l| l.name.as_str()).collect();
                PyValueError::new_err(format!("{what}: {e} (links: {})", links.join(", ")))
            })?;
            let (w, frame) = match value.cast::<PyTuple>() {
                Ok(t) if t.len() == 2 && t.get_item(1)?.is_instance_of::<PyString>() => {
                    let f: String = t.get_item(1)?.extract()?;
                    let frame = match f.as_str() {
                        "link" => WrenchFrame::Link,
                        "world" => WrenchFrame::World,
                        _ => {
                            return Err(PyValueError::new_err(format!(
                                "{what}: frame must be \"link\" or \"world\", got {f:?}"
                            )))
                        }
                    };
                    (t.get_item(0)?, frame)
                }
                _ => (value, WrenchFrame::Link),
            };
            let arg = read(&w, &what, 6)?;
            if let Some(x) = arg.data.iter().find(|x| !x.is_finite()) {
                return Err(PyValueError::new_err(format!("{what} is not finite: {x}")));
            }
            items.push((link, frame, arg));
        }
        Ok(Some(Wrenches { items }))
    }

    /// The batch sizes of the wrenches, for [`batch_of`].
    pub fn args(&self) -> Vec<(&Arg, &str)> {
        self.items.iter().map(|(l, _, a)| (a, l.as_str())).collect()
    }

    /// The per-body wrenches (in each body's frame; with a floating base the base's last) of
    /// state `k` at positions `q` (`nq` entries).
    pub fn on_bodies(&self, robot: &Robot, k: usize, q: &[f64], out: &mut [Wrench]) {
        out.iter_mut().for_each(|w| *w = Wrench::zeros());
        let world = self.items.iter().any(|(_, f, _)| *f == WrenchFrame::World);
        // q was checked (length, finite, quaternion): these cannot fail.
        let poses = match (world, robot.split_q(q)) {
            (true, Ok((base, qj))) => {
                let mut p = robot.forward_kinematics(qj).unwrap_or_default();
                p.iter_mut().for_each(|x| *x = base.compose(x));
                p.push(base);
                p
            }
            _ => Vec::new(),
        };
        for (link, frame, arg) in &self.items {
            if let Ok(Some((b, w))) =
                robot.external_wrench_on_body(link, *frame, &wrench(arg.row(k)), &poses)
            {
                out[b] += w;
            }
        }
    }
}

/// Writes `values` (shape `(n,)` or `(B, n)` as `rows`) into a float64 array: `out` if given
/// (checked: float64, that shape, writeable), else a new one.
pub fn output<'py>(
    py: Python<'py>,
    values: Vec<f64>,
    rows: Option<usize>,
    n: usize,
    out: Option<&Bound<'py, PyAny>>,
    name: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let shape: Vec<usize> = match rows {
        None => vec![n],
        Some(b) => vec![b, n],
    };
    output_shaped(py, values, &shape, out, name)
}

/// Checks that `out` is a float64 array of `shape` (an `out=` buffer).
pub fn check_out<'a, 'py>(
    out: &'a Bound<'py, PyAny>,
    shape: &[usize],
    name: &str,
) -> PyResult<&'a Bound<'py, PyArrayDyn<f64>>> {
    let arr = out.cast::<PyArrayDyn<f64>>().map_err(|_| {
        PyTypeError::new_err(format!(
            "{name}: expected a float64 numpy array of shape {shape:?}, got {}",
            type_name(out)
        ))
    })?;
    if arr.shape() != shape {
        return Err(PyValueError::new_err(format!(
            "{name}: expected shape {shape:?}, got {:?}",
            arr.shape()
        )));
    }
    arr.try_readwrite()
        .map_err(|e| PyValueError::new_err(format!("{name}: the array is not writeable ({e})")))?;
    Ok(arr)
}

/// Writes `values` (row-major, of `shape`) into a float64 array: `out` if given (checked by
/// [`check_out`], and writeable; any memory layout, a C-contiguous one by one copy), else a
/// new one.
pub fn output_shaped<'py>(
    py: Python<'py>,
    values: Vec<f64>,
    shape: &[usize],
    out: Option<&Bound<'py, PyAny>>,
    name: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let Some(out) = out.filter(|o| !o.is_none()) else {
        let arr = numpy::PyArray1::from_vec(py, values);
        return Ok(arr.reshape(shape.to_vec())?.into_any());
    };
    let arr = check_out(out, shape, name)?;
    let mut w = arr
        .try_readwrite()
        .map_err(|e| PyValueError::new_err(format!("{name}: the array is not writeable ({e})")))?;
    if let (true, Ok(dst)) = (w.is_c_contiguous(), w.as_slice_mut()) {
        dst.copy_from_slice(&values);
        return Ok(out.clone());
    }
    let mut view = w.as_array_mut();
    for (d, s) in view.iter_mut().zip(values) {
        *d = s;
    }
    Ok(out.clone())
}

/// The Python type name of `obj`, for messages.
pub fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "?".into())
}
