//! pyo3 bindings: thin conversions between numpy/Python values and the Rust core.
use std::panic::AssertUnwindSafe;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use pyo3::exceptions::{PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyBool, PyDict, PyInt, PyList, PyString, PyTuple, PyType};

use rayon::{ThreadPool, ThreadPoolBuilder};

use crate::error::{Error, Key, Loc};

mod collision;
mod physics;
mod planning;
mod retime;
mod swarm;

/// `fbswarm.errors.FbswarmError`, the one exception of bad input (a `ValueError`).
fn fbswarm_error(py: Python<'_>) -> PyResult<&Bound<'_, PyType>> {
    static TYPE: PyOnceLock<Py<PyType>> = PyOnceLock::new();
    TYPE.import(py, "fbswarm.errors", "FbswarmError")
}

/// `fbswarm.errors.FbswarmWarning`, the warning of an input default that changes the physics.
fn fbswarm_warning(py: Python<'_>) -> PyResult<&Bound<'_, PyType>> {
    static TYPE: PyOnceLock<Py<PyType>> = PyOnceLock::new();
    TYPE.import(py, "fbswarm.errors", "FbswarmWarning")
}

/// Issues an `FbswarmWarning` through Python's `warnings` module, attributed to the Python
/// code that called into the core (an "error" filter makes it raise).
pub(crate) fn warn(py: Python<'_>, loc: &Loc, message: &str, file: Option<&str>) -> PyResult<()> {
    let warning = fbswarm_warning(py)?.call1((loc_tuple(py, loc)?, message, file))?;
    let kwargs = PyDict::new(py);
    kwargs.set_item("stacklevel", 1)?;
    py.import("warnings")?
        .getattr("warn")?
        .call((warning,), Some(&kwargs))?;
    Ok(())
}

/// A location as the tuple Python sees on `FbswarmError.loc`.
fn loc_tuple<'py>(py: Python<'py>, loc: &Loc) -> PyResult<Bound<'py, PyTuple>> {
    let items = loc
        .keys()
        .iter()
        .map(|k| match k {
            Key::Field(name) => pyo3::types::PyString::new(py, name).into_any(),
            Key::Index(i) => pyo3::types::PyInt::new(py, *i).into_any(),
        })
        .collect::<Vec<_>>();
    PyTuple::new(py, items)
}

/// The one conversion of core errors into Python exceptions: a bad input is an
/// `FbswarmError` (a `ValueError`) with its location as `.loc`, a file problem an `OSError`.
pub(crate) fn to_py_err(e: Error) -> PyErr {
    match e {
        Error::Invalid {
            ref loc,
            ref message,
            ref file,
        } => Python::attach(|py| {
            let made = fbswarm_error(py).and_then(|cls| {
                cls.call1((loc_tuple(py, loc)?, message.as_str(), file.as_deref()))
            });
            match made {
                Ok(err) => PyErr::from_value(err),
                Err(_) => PyValueError::new_err(e.to_string()),
            }
        }),
        Error::Io { .. } => PyOSError::new_err(e.to_string()),
    }
}

/// Threads of the pool at most (`RAYON_NUM_THREADS` above it is an error, not 20000 threads).
pub(crate) const MAX_THREADS: usize = 1024;

/// The threads `RAYON_NUM_THREADS` asks for (unset or 0: one per core).
fn pool_threads() -> Result<usize, Error> {
    let Ok(text) = std::env::var("RAYON_NUM_THREADS") else {
        return Ok(0);
    };
    match text.trim().parse::<usize>() {
        Ok(n) if n <= MAX_THREADS => Ok(n),
        _ => Err(Error::invalid(
            "RAYON_NUM_THREADS",
            format!(
                "must be a number of threads from 0 (one per core) to {MAX_THREADS}, got {text:?}"
            ),
        )),
    }
}

/// The rayon pool of this process, built on first use. A process forked from one that
/// used it (Linux `multiprocessing`, `os.fork`) gets a pool of its own: the parent's
/// threads do not exist in the child, and waiting on them would hang. rayon's global pool
/// is never used by the bindings for that reason.
pub(crate) fn pool() -> PyResult<Arc<ThreadPool>> {
    static POOL: Mutex<Option<(u32, Arc<ThreadPool>)>> = Mutex::new(None);
    let pid = std::process::id();
    let mut slot = POOL.lock().unwrap_or_else(|e| e.into_inner());
    if let Some((owner, pool)) = slot.as_ref() {
        if *owner == pid {
            return Ok(pool.clone());
        }
    }
    let threads = pool_threads().map_err(to_py_err)?;
    let built = ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("fbswarm-{i}"))
        .build()
        .map_err(|e| PyRuntimeError::new_err(format!("cannot start the worker threads: {e}")))?;
    if let Some((_, parent)) = slot.take() {
        // The parent's pool: its threads are not in this process, so it is never dropped
        // (dropping would signal threads that are not there).
        std::mem::forget(parent);
    }
    let pool = Arc::new(built);
    *slot = Some((pid, pool.clone()));
    Ok(pool)
}

/// A caught panic as a Python `RuntimeError` (a bug of the core, not of the input).
fn panic_error(panic: Box<dyn std::any::Any + Send>) -> PyErr {
    let text = panic
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| panic.downcast_ref::<String>().cloned())
        .unwrap_or_default();
    PyRuntimeError::new_err(format!("internal error in fbswarm's core: {text}"))
}

/// Runs `f` with the GIL released and returns its value; a panic in it (a bug) becomes a
/// Python `RuntimeError` here instead of crossing into Python as a `PanicException`.
pub(crate) fn detached<T: Send>(py: Python<'_>, f: impl FnOnce() -> T + Send) -> PyResult<T> {
    py.detach(|| std::panic::catch_unwind(AssertUnwindSafe(f)))
        .map_err(panic_error)
}

/// As [`detached`], but Ctrl-C is watched meanwhile (on this, the main, thread): it sets
/// `cancel`, which `f` is expected to heed soon, and the KeyboardInterrupt is raised once `f`
/// has returned.
pub(crate) fn detached_interruptible<T: Send>(
    py: Python<'_>,
    cancel: &AtomicBool,
    f: impl FnOnce() -> T + Send,
) -> PyResult<T> {
    let mut raised: Option<PyErr> = None;
    let out = py.detach(|| {
        std::thread::scope(|scope| {
            let (done_tx, done_rx) = std::sync::mpsc::channel();
            let work = scope.spawn(move || {
                let out = std::panic::catch_unwind(AssertUnwindSafe(f));
                let _ = done_tx.send(());
                out
            });
            while done_rx.recv_timeout(Duration::from_millis(20)).is_err() {
                if work.is_finished() {
                    break;
                }
                if raised.is_none() {
                    if let Err(e) = Python::attach(|py| py.check_signals()) {
                        raised = Some(e);
                        cancel.store(true, Ordering::Relaxed);
                    }
                }
            }
            work.join().unwrap_or_else(Err)
        })
    });
    if let Some(e) = raised {
        return Err(e);
    }
    out.map_err(panic_error)
}

/// A real-number argument as given: any int or float, but a bool is kept as an error, so
/// that the binding can name the argument (`Real::get`); pyo3 extracts a bool as 1.0.
#[derive(Clone, Debug)]
pub(crate) struct Real(std::result::Result<f64, String>);

impl Real {
    pub(crate) const fn of(v: f64) -> Real {
        Real(Ok(v))
    }

    /// The number, or an `FbswarmError` at `loc`.
    pub(crate) fn get(&self, loc: &str) -> PyResult<f64> {
        self.0.clone().map_err(|m| invalid(loc, m))
    }
}

impl<'a, 'py> FromPyObject<'a, 'py> for Real {
    type Error = PyErr;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        if obj.is_instance_of::<PyBool>() {
            return Ok(Real(Err("expected a number, got a bool".into())));
        }
        Ok(Real(match obj.extract::<f64>() {
            Ok(v) => Ok(v),
            Err(_) => Err(format!("expected a number, got {}", type_name(&obj))),
        }))
    }
}

/// What a value of an argument's type is, for the message when one is not.
pub(crate) trait Expected {
    const WHAT: &'static str;
}

impl Expected for String {
    const WHAT: &'static str = "a string";
}
impl Expected for bool {
    const WHAT: &'static str = "True or False";
}
impl Expected for Vec<f64> {
    const WHAT: &'static str = "a sequence of numbers";
}
impl Expected for Vec<bool> {
    const WHAT: &'static str = "a sequence of True or False";
}
impl Expected for Vec<Vec<f64>> {
    const WHAT: &'static str = "a sequence of sequences of numbers";
}
impl Expected for (Vec<f64>, Vec<f64>) {
    const WHAT: &'static str = "a pair (lower, upper) of sequences of numbers";
}
impl<'py> Expected for numpy::PyArrayLikeDyn<'py, f64, numpy::AllowTypeChange> {
    const WHAT: &'static str = "numbers (an array)";
}
impl<'py> Expected for numpy::PyReadonlyArray2<'py, f64> {
    const WHAT: &'static str = "a 2-D array of floats";
}

/// An argument as given: its value, or why it is not one. Its extraction never fails, so
/// that the binding raises an `FbswarmError` located at the argument's name (`Arg::get`)
/// where pyo3 would raise a `TypeError`, or numpy a `ValueError`, that names nothing.
pub(crate) struct Arg<T>(std::result::Result<T, String>);

impl<T> Arg<T> {
    /// A default value.
    pub(crate) fn of(v: T) -> Arg<T> {
        Arg(Ok(v))
    }

    /// The value, or an `FbswarmError` at `loc`.
    pub(crate) fn get(self, loc: &str) -> PyResult<T> {
        self.0.map_err(|m| invalid(loc, m))
    }
}

impl<'a, 'py, T> FromPyObject<'a, 'py> for Arg<T>
where
    T: FromPyObject<'a, 'py> + Expected,
    T::Error: Into<PyErr>,
{
    type Error = PyErr;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        match obj.extract::<T>() {
            Ok(v) => Ok(Arg(Ok(v))),
            Err(e) => Ok(Arg(Err(not_a(T::WHAT, &obj, e.into())?))),
        }
    }
}

/// The message for `obj`, which is not `what`: "expected a Robot, got None". Only a
/// `TypeError` or `ValueError` of the conversion is such a message; any other error (a
/// `KeyboardInterrupt`, a `MemoryError`) propagates.
fn not_a(what: &str, obj: &Bound<'_, PyAny>, err: PyErr) -> PyResult<String> {
    let py = obj.py();
    if !(err.is_instance_of::<pyo3::exceptions::PyTypeError>(py)
        || err.is_instance_of::<PyValueError>(py))
    {
        return Err(err);
    }
    let got = if obj.is_none()
        || obj.is_instance_of::<PyString>()
        || obj.is_instance_of::<PyBool>()
        || obj.is_instance_of::<PyInt>()
        || obj.is_instance_of::<pyo3::types::PyFloat>()
    {
        short_repr(obj)
    } else {
        format!("a {}", type_name(obj))
    };
    let mut text = format!("expected {what}, got {got}");
    if err.is_instance_of::<PyValueError>(py) {
        // numpy's reason: "could not convert string to float: 'x'", "inhomogeneous shape"
        let reason = err.value(py).to_string();
        if let Some(line) = reason.lines().next() {
            text = format!("{text} ({line})");
        }
    }
    Ok(text)
}

/// A 1-D array of numbers (any sequence numpy reads as one), or why the argument is not one.
pub(crate) struct Vector(std::result::Result<Vec<f64>, String>);

impl Vector {
    /// The values, or an `FbswarmError` at `loc`.
    pub(crate) fn get(self, loc: &str) -> PyResult<Vec<f64>> {
        self.0.map_err(|m| invalid(loc, m))
    }
}

impl<'a, 'py> FromPyObject<'a, 'py> for Vector {
    type Error = PyErr;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        const WHAT: &str = "a 1-D array of numbers";
        if obj.is_none() || obj.is_instance_of::<PyString>() {
            return Ok(Vector(Err(format!(
                "expected {WHAT}, got {}",
                short_repr(&obj)
            ))));
        }
        if let Some(i) = bool_items(&obj) {
            return Ok(Vector(Err(match i {
                None => format!("expected {WHAT}, got a bool"),
                Some(i) => format!("expected {WHAT}, got a bool at [{i}]"),
            })));
        }
        use numpy::PyUntypedArrayMethods;
        match obj.extract::<numpy::PyArrayLikeDyn<'py, f64, numpy::AllowTypeChange>>() {
            Ok(a) if a.ndim() == 1 => Ok(Vector(Ok(a.as_array().iter().copied().collect()))),
            Ok(a) if a.ndim() == 0 => {
                Ok(Vector(Err(format!("expected {WHAT}, got a single number"))))
            }
            Ok(a) => Ok(Vector(Err(format!(
                "expected {WHAT}, got an array of shape {:?}",
                a.shape()
            )))),
            Err(e) => Ok(Vector(Err(not_a(WHAT, &obj, e)?))),
        }
    }
}

/// `Some(None)` when `obj` is a bool, `Some(Some(i))` when a list or tuple holds one at `i`
/// (numpy would read it as 0 or 1).
fn bool_items(obj: &Bound<'_, PyAny>) -> Option<Option<usize>> {
    if obj.is_instance_of::<PyBool>() {
        return Some(None);
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let items = obj.try_iter().ok()?;
        for (i, item) in items.enumerate() {
            if item.ok()?.is_instance_of::<PyBool>() {
                return Some(Some(i));
            }
        }
    }
    None
}

/// A file path: a str, an `os.PathLike` or bytes (as `os.fsencode` gives), or why the
/// argument is not one.
pub(crate) struct FsPath(std::result::Result<std::path::PathBuf, String>);

impl FsPath {
    /// The path, or an `FbswarmError` at `loc`.
    pub(crate) fn get(self, loc: &str) -> PyResult<std::path::PathBuf> {
        self.0.map_err(|m| invalid(loc, m))
    }
}

impl<'a, 'py> FromPyObject<'a, 'py> for FsPath {
    type Error = PyErr;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        let py = obj.py();
        // os.fspath, then bytes decoded as the file system does (os.fsdecode).
        let os = py.import("os")?;
        let path = match os.getattr("fspath")?.call1((&*obj,)) {
            Ok(p) => p,
            Err(e) => {
                return Ok(FsPath(Err(not_a(
                    "a path (str, bytes or os.PathLike)",
                    &obj,
                    e,
                )?)))
            }
        };
        let path = if path.is_instance_of::<pyo3::types::PyBytes>() {
            os.getattr("fsdecode")?.call1((path,))?
        } else {
            path
        };
        Ok(FsPath(path.extract::<std::path::PathBuf>().map_err(|e| {
            let e: PyErr = e.into();
            e.value(py).to_string()
        })))
    }
}

/// An integer argument `loc` within `[lo, hi]`. A bool is not a number here, and an integer
/// that does not fit is out of range (not an OverflowError).
pub(crate) fn int_arg(loc: &str, v: &Bound<'_, PyAny>, lo: i128, hi: i128) -> PyResult<i128> {
    if v.is_instance_of::<PyBool>() {
        return Err(invalid(loc, "expected an integer, got a bool"));
    }
    if !v.is_instance_of::<PyInt>() && v.hasattr("__index__").unwrap_or(false) {
        // numpy integers
        return int_arg(loc, &v.call_method0("__index__")?, lo, hi);
    }
    if !v.is_instance_of::<PyInt>() {
        return Err(invalid(
            loc,
            format!("expected an integer, got {}", type_name(v)),
        ));
    }
    match v.extract::<i128>() {
        Ok(i) if (lo..=hi).contains(&i) => Ok(i),
        _ if hi >= u64::MAX as i128 => Err(invalid(
            loc,
            format!("must be an integer >= {lo}, got {}", short_repr(v)),
        )),
        _ => Err(invalid(
            loc,
            format!("must be from {lo} to {hi}, got {}", short_repr(v)),
        )),
    }
}

/// [`int_arg`] as a `usize`.
pub(crate) fn usize_arg(loc: &str, v: &Bound<'_, PyAny>, lo: usize, hi: usize) -> PyResult<usize> {
    int_arg(loc, v, lo as i128, hi as i128).map(|i| i as usize)
}

fn type_name(v: &Bound<'_, PyAny>) -> String {
    v.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "?".into())
}

/// At most 40 characters of `repr(v)`.
fn short_repr(v: &Bound<'_, PyAny>) -> String {
    let text = v.repr().map(|r| r.to_string()).unwrap_or_default();
    if text.chars().count() > 40 {
        format!("{}…", text.chars().take(40).collect::<String>())
    } else {
        text
    }
}

/// How deep a dict of the robot schema may nest (it needs 4 levels).
const MAX_DEPTH: usize = 32;

/// `v` as plain Python data for the schema readers: numpy arrays and scalars become lists and
/// numbers (`inertia=np.eye(3)`), tuples lists. Without `bools` (the robot schema has no bool
/// field) a bool is an error at its location rather than 1.0.
pub(crate) fn plain_data<'py>(
    v: &Bound<'py, PyAny>,
    loc: &mut Vec<Key>,
    bools: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let py = v.py();
    let here = |loc: &Vec<Key>| Loc(loc.clone());
    if loc.len() > MAX_DEPTH {
        return Err(to_py_err(Error::invalid(here(loc), "nested too deeply")));
    }
    if v.is_instance_of::<PyBool>() {
        if bools {
            return Ok(v.clone());
        }
        return Err(to_py_err(Error::invalid(
            here(loc),
            "expected a number or a string, got a bool",
        )));
    }
    if let Ok(d) = v.cast::<PyDict>() {
        let out = PyDict::new(py);
        for (k, item) in d.iter() {
            if !k.is_instance_of::<PyString>() {
                // Located at the key itself, not at "?" (serde's mark for a key it cannot name).
                let mut at = loc.clone();
                at.push(Key::Field(k.repr()?.to_string()));
                return Err(to_py_err(Error::invalid(
                    Loc(at),
                    format!(
                        "keys must be strings, got the {} {}",
                        k.get_type().name()?,
                        k.repr()?
                    ),
                )));
            }
            loc.push(Key::Field(k.str()?.to_string()));
            let plain = plain_data(&item, loc, bools)?;
            loc.pop();
            out.set_item(k, plain)?;
        }
        return Ok(out.into_any());
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let out = PyList::empty(py);
        for (i, item) in v.try_iter()?.enumerate() {
            loc.push(Key::Index(i));
            let plain = plain_data(&item?, loc, bools)?;
            loc.pop();
            out.append(plain)?;
        }
        return Ok(out.into_any());
    }
    if !v.is_instance_of::<PyString>() && v.hasattr("tolist")? {
        // a numpy array or scalar
        let listed = v.call_method0("tolist")?;
        if listed.is(v) {
            return Ok(listed);
        }
        return plain_data(&listed, loc, bools);
    }
    Ok(v.clone())
}

/// A bad argument of the bindings, named by its location (`"options.w"`, `"x"`).
pub(crate) fn invalid(loc: impl Into<Loc>, message: impl Into<String>) -> PyErr {
    to_py_err(Error::invalid(loc, message))
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("FbswarmError", fbswarm_error(m.py())?)?;
    physics::register(m)?;
    collision::register(m)?;
    planning::register(m)?;
    retime::register(m)?;
    swarm::register(m)?;
    Ok(())
}
