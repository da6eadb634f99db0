//! Bindings of the swarm optimizers: `TestFunction`, `Objective`, `_minimize` and
//! `_lambda_schedule`. The Python-facing API (signatures, docs, `OptimizeResult`) is
//! `fbswarm/optimize.py`, which checks nothing: the arguments of a run come here as they
//! are, become [`Value`]s and are checked once by the core's options builder
//! ([`SwarmOptions::build`]); its errors reach Python through `to_py_err`.
//!
//! Rust objectives run with the GIL released (rayon may evaluate the population in parallel);
//! the GIL is taken back once per iteration, only to check for Ctrl-C (at most every 20 ms)
//! and to call the callback. Python callables are evaluated with the GIL held, sequentially
//! (or as one vectorised call per iteration), and their exceptions propagate unchanged.
use std::sync::Arc;
use std::time::{Duration, Instant};

use numpy::ndarray::{ArrayD, IxDyn};
use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArrayLikeDyn, PyArrayMethods};
use pyo3::exceptions::PyKeyboardInterrupt;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyBytes, PyDict, PyFloat, PyInt, PyString};

use super::{invalid, to_py_err};
use crate::functions::TestFunction;
use crate::swarm::{
    check_dim, lambda, Flow, Objective, Outcome, Progress, Schedule, Swarm, SwarmOptions,
    TerminationReason, Value, MAX_DIM,
};

/// Applies `f` to the last axis of `x`: a 1-D array gives a float, an (…, D) array an array
/// of shape (…).
fn apply_rows<'py>(
    py: Python<'py>,
    x: super::Arg<PyArrayLikeDyn<'py, f64, AllowTypeChange>>,
    dim: Option<usize>,
    f: impl Fn(&[f64]) -> f64,
) -> PyResult<Bound<'py, PyAny>> {
    let x = x.get("x")?;
    let a = x.as_array();
    let shape = a.shape().to_vec();
    let Some(&d) = shape.last() else {
        return Err(invalid("x", "expected a 1-D or higher array, got a scalar"));
    };
    if let Some(want) = dim {
        if want != d {
            return Err(invalid(
                "x",
                format!("the objective has {want} variables, got arrays of {d}"),
            ));
        }
    }
    let data: Vec<f64> = a.iter().copied().collect();
    if shape.len() == 1 {
        return Ok(PyFloat::new(py, f(&data)).into_any());
    }
    let values: Vec<f64> = if d == 0 {
        // Rows of no coordinates: one value each.
        vec![f(&[]); shape[..shape.len() - 1].iter().product()]
    } else {
        data.chunks(d).map(&f).collect()
    };
    let out = ArrayD::from_shape_vec(IxDyn(&shape[..shape.len() - 1]), values)
        .map_err(|e| invalid("x", e.to_string()))?;
    Ok(out.into_pyarray(py).into_any())
}

/// A built-in test function of Table 2, usable by `minimize` (evaluated in Rust, no Python
/// per evaluation) and callable on numpy arrays (a point, or rows of points).
#[pyclass(name = "TestFunction", module = "fbswarm._core", frozen)]
pub struct PyTestFunction {
    pub(crate) function: TestFunction,
}

#[pymethods]
impl PyTestFunction {
    #[new]
    fn new(name: super::Arg<String>) -> PyResult<Self> {
        let function = TestFunction::from_name(&name.get("name")?).map_err(to_py_err)?;
        Ok(PyTestFunction { function })
    }

    #[getter]
    fn name(&self) -> &'static str {
        self.function.name()
    }

    /// The paper's search range (lo, hi) in each coordinate (Table 2).
    #[getter]
    fn range(&self) -> (f64, f64) {
        self.function.range()
    }

    /// The paper's box for `dim` coordinates: a list of (lo, hi) pairs.
    fn bounds(&self, dim: &Bound<'_, PyAny>) -> PyResult<Vec<(f64, f64)>> {
        let dim = super::usize_arg("dim", dim, 0, MAX_DIM)?;
        Ok(vec![self.function.range(); dim])
    }

    fn __call__<'py>(
        &self,
        py: Python<'py>,
        x: super::Arg<PyArrayLikeDyn<'py, f64, AllowTypeChange>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let f = self.function;
        apply_rows(py, x, None, move |r| f.eval(r))
    }

    fn __repr__(&self) -> String {
        format!("fbswarm.functions.{}", self.function.name())
    }
}

/// A Rust objective of fixed dimension (the planner's problems are exposed as these).
#[pyclass(name = "Objective", module = "fbswarm._core", frozen)]
pub struct PyObjective {
    pub(crate) inner: Arc<dyn Objective + Send + Sync>,
    pub(crate) name: String,
}

impl PyObjective {
    /// Wraps a Rust objective for `minimize`.
    #[allow(dead_code)]
    pub(crate) fn new(inner: Arc<dyn Objective + Send + Sync>, name: impl Into<String>) -> Self {
        PyObjective {
            inner,
            name: name.into(),
        }
    }
}

#[pymethods]
impl PyObjective {
    #[getter]
    fn dim(&self) -> usize {
        self.inner.dim()
    }

    #[getter]
    fn name(&self) -> &str {
        &self.name
    }

    fn __call__<'py>(
        &self,
        py: Python<'py>,
        x: super::Arg<PyArrayLikeDyn<'py, f64, AllowTypeChange>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let inner = self.inner.clone();
        apply_rows(py, x, Some(inner.dim()), move |r| inner.evaluate(r))
    }

    fn __repr__(&self) -> String {
        format!(
            "<fbswarm Objective {} (D = {})>",
            self.name,
            self.inner.dim()
        )
    }
}

/// A Python value as the core's [`Value`], converted as it is: the builder
/// ([`SwarmOptions::build`]) checks it. Numbers, strings, None and bools keep their type;
/// dicts are tables, numpy arrays arrays, other iterables lists; an object with `lb` and `ub`
/// (`scipy.optimize.Bounds`) is a table of the two.
pub(crate) fn to_value(v: &Bound<'_, PyAny>) -> Value {
    to_value_at(v, 0)
}

fn to_value_at(v: &Bound<'_, PyAny>, depth: usize) -> Value {
    let type_name = || {
        v.get_type()
            .name()
            .map(|n| n.to_string())
            .unwrap_or_else(|_| "?".into())
    };
    if depth > 32 {
        return Value::Other(format!("{} nested too deeply", type_name()));
    }
    if v.is_none() {
        return Value::None;
    }
    if v.is_instance_of::<PyBool>() || matches!(type_name().as_str(), "bool" | "bool_") {
        // numpy's bool too
        return Value::Bool(v.is_truthy().unwrap_or(false));
    }
    if v.is_instance_of::<PyInt>() {
        return match v.extract::<i128>() {
            Ok(i) => Value::Int(i),
            Err(_) => Value::BigInt(v.str().map(|s| s.to_string()).unwrap_or_default()),
        };
    }
    if v.is_instance_of::<PyFloat>() {
        return v
            .extract::<f64>()
            .map_or(Value::Other(type_name()), Value::Real);
    }
    if let Ok(s) = v.cast::<PyString>() {
        return Value::Str(s.to_string());
    }
    if let Ok(d) = v.cast::<PyDict>() {
        return Value::Map(
            d.iter()
                .map(|(k, item)| (to_value_at(&k, depth + 1), to_value_at(&item, depth + 1)))
                .collect(),
        );
    }
    if v.is_instance_of::<PyBytes>() {
        return Value::Other(type_name());
    }
    if let (Ok(lb), Ok(ub)) = (v.getattr("lb"), v.getattr("ub")) {
        return Value::Map(vec![
            (Value::Str("lb".into()), to_value_at(&lb, depth + 1)),
            (Value::Str("ub".into()), to_value_at(&ub, depth + 1)),
        ]);
    }
    if let (Ok(shape), Ok(_)) = (v.getattr("shape"), v.getattr("dtype")) {
        // a numpy array or scalar: its items by `tolist` of the flat array
        let shape: Option<Vec<usize>> = shape.extract().ok();
        return match shape {
            Some(shape) if shape.is_empty() => v
                .call_method0("item")
                .map_or(Value::Other(type_name()), |i| to_value_at(&i, depth + 1)),
            Some(shape) => match v
                .call_method0("ravel")
                .and_then(|flat| flat.call_method0("tolist"))
                .map(|items| to_value_at(&items, depth + 1))
            {
                Ok(Value::List(items)) => Value::Array { shape, items },
                _ => Value::Other(type_name()),
            },
            None => Value::Other(type_name()),
        };
    }
    if v.hasattr("__index__").unwrap_or(false) {
        if let Ok(i) = v.call_method0("__index__") {
            return to_value_at(&i, depth + 1);
        }
    }
    if v.hasattr("__iter__").unwrap_or(false) {
        if let Ok(iter) = v.try_iter() {
            let items: PyResult<Vec<Value>> = iter
                .map(|item| item.map(|i| to_value_at(&i, depth + 1)))
                .collect();
            if let Ok(items) = items {
                return Value::List(items);
            }
        }
        return Value::Other(type_name());
    }
    if v.hasattr("__float__").unwrap_or(false) {
        if let Ok(x) = v.extract::<f64>() {
            return Value::Real(x);
        }
    }
    Value::Other(type_name())
}

/// What the driver needs from the Python side once per iteration.
struct Watch {
    /// `fbswarm.optimize._call_callback` and the user's callback.
    callback: Option<(Py<PyAny>, Py<PyAny>)>,
    last_check: Instant,
}

impl Watch {
    /// Checks for Ctrl-C and calls the callback (not after the initial evaluation). Needs the
    /// GIL.
    fn observe(&mut self, py: Python<'_>, p: &Progress, force: bool) -> PyResult<Flow> {
        if force
            || self.callback.is_some()
            || self.last_check.elapsed() >= Duration::from_millis(20)
        {
            self.last_check = Instant::now();
            if let Err(e) = py.check_signals() {
                if e.is_instance_of::<PyKeyboardInterrupt>(py) {
                    return Ok(Flow::Stop(TerminationReason::Interrupted));
                }
                return Err(e);
            }
        }
        if let (Some((call, user)), true) = (&self.callback, p.nit > 0) {
            let x = PyArray1::from_slice(py, p.x);
            let args = (
                user,
                p.nit,
                p.nfev,
                x,
                p.fun,
                p.mean,
                p.elapsed.as_secs_f64(),
            );
            let r = match call.call1(py, args) {
                Ok(r) => r,
                Err(e) if e.is_instance_of::<PyKeyboardInterrupt>(py) => {
                    return Ok(Flow::Stop(TerminationReason::Interrupted))
                }
                Err(e) => return Err(e),
            };
            if r.bind(py).is_truthy()? {
                return Ok(Flow::Stop(TerminationReason::Callback));
            }
        }
        Ok(Flow::Continue)
    }
}

/// Evaluates a Python callable on the rows of `x` (GIL held). A KeyboardInterrupt raised
/// inside it ends the run with the best so far; any other exception propagates.
fn eval_python(
    py: Python<'_>,
    fun: &Bound<'_, PyAny>,
    vectorized: bool,
    m: usize,
    d: usize,
    x: &[f64],
    out: &mut [f64],
) -> PyResult<Flow> {
    let interrupted = |e: PyErr| -> PyResult<Flow> {
        if e.is_instance_of::<PyKeyboardInterrupt>(py) {
            Ok(Flow::Stop(TerminationReason::Interrupted))
        } else {
            Err(e)
        }
    };
    if vectorized {
        let arr = PyArray1::from_slice(py, x).reshape([m, d])?;
        let r = match fun.call1((arr,)) {
            Ok(r) => r,
            Err(e) => return interrupted(e),
        };
        // Numbers only: numpy would read None as NaN and a bool as 0 or 1.
        let r = py.import("numpy")?.getattr("asarray")?.call1((r,))?;
        let kind: String = r.getattr("dtype")?.getattr("kind")?.extract()?;
        if !matches!(kind.as_str(), "f" | "i" | "u") {
            return Err(invalid(
                "fun",
                format!(
                    "a vectorized objective must return an array of M numbers, got dtype {}",
                    r.getattr("dtype")?.str()?
                ),
            ));
        }
        let vals: PyArrayLikeDyn<'_, f64, AllowTypeChange> = r.extract().map_err(|_| {
            invalid(
                "fun",
                "a vectorized objective must return an array of M numbers",
            )
        })?;
        let a = vals.as_array();
        if a.len() != m {
            return Err(invalid(
                "fun",
                format!(
                    "a vectorized objective must return {m} values (one per row), got shape {:?}",
                    a.shape()
                ),
            ));
        }
        for (o, v) in out.iter_mut().zip(a.iter()) {
            *o = *v;
        }
    } else {
        for (i, o) in out.iter_mut().enumerate() {
            let row = PyArray1::from_slice(py, &x[i * d..(i + 1) * d]);
            let r = match fun.call1((row,)) {
                Ok(r) => r,
                Err(e) => return interrupted(e),
            };
            *o = objective_value(&r)?;
        }
    }
    Ok(Flow::Continue)
}

/// The number an objective returned: an int or a float (numpy's too), not a bool or None.
fn objective_value(r: &Bound<'_, PyAny>) -> PyResult<f64> {
    let bad = || {
        invalid(
            "fun",
            format!(
                "the objective must return a number, got {}",
                r.get_type()
                    .name()
                    .map(|n| n.to_string())
                    .unwrap_or_default()
            ),
        )
    };
    if r.is_instance_of::<pyo3::types::PyBool>() || r.is_instance_of::<numpy::PyArrayDescr>() {
        return Err(bad());
    }
    if let Ok(kind) = r
        .getattr("dtype")
        .and_then(|d| d.getattr("kind"))
        .and_then(|k| k.extract::<String>())
    {
        if !matches!(kind.as_str(), "f" | "i" | "u") {
            return Err(bad());
        }
    }
    r.extract::<f64>().map_err(|_| bad())
}

fn outcome_dict<'py>(py: Python<'py>, o: Outcome, method: &str) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("success", o.success())?;
    d.set_item("message", o.message())?;
    d.set_item("x", o.x.into_pyarray(py))?;
    d.set_item("fun", o.fun)?;
    d.set_item("nit", o.nit)?;
    d.set_item("nfev", o.nfev)?;
    d.set_item("seed", o.seed)?;
    d.set_item("elapsed", o.elapsed.as_secs_f64())?;
    d.set_item("method", method)?;
    d.set_item(
        "reason",
        match o.reason {
            TerminationReason::MaxIterations => "maxiter",
            TerminationReason::TargetReached => "target",
            TerminationReason::MaxTime => "max_time",
            TerminationReason::Callback => "callback",
            TerminationReason::Interrupted => "interrupted",
        },
    )?;
    d.set_item("best", o.best.into_pyarray(py))?;
    d.set_item("mean", o.mean.into_pyarray(py))?;
    let rows = o.fpbest.len();
    d.set_item(
        "pbest",
        PyArray1::from_vec(py, o.pbest).reshape([rows, o.dim])?,
    )?;
    d.set_item("fpbest", o.fpbest.into_pyarray(py))?;
    match o.positions {
        Some(p) => {
            let k = p.len() / (o.popsize * o.dim).max(1);
            d.set_item(
                "positions",
                PyArray1::from_vec(py, p).reshape([k, o.popsize, o.dim])?,
            )?
        }
        None => d.set_item("positions", py.None())?,
    }
    Ok(d)
}

/// The options builder fed with the Python arguments as they are: the core checks them all.
#[allow(clippy::too_many_arguments)]
fn builder(
    bounds: &Bound<'_, PyAny>,
    method: &Bound<'_, PyAny>,
    popsize: &Bound<'_, PyAny>,
    maxiter: &Bound<'_, PyAny>,
    options: &Bound<'_, PyAny>,
    init: &Bound<'_, PyAny>,
    boundary: &Bound<'_, PyAny>,
    target: &Bound<'_, PyAny>,
    max_time: &Bound<'_, PyAny>,
    keep_positions: &Bound<'_, PyAny>,
) -> SwarmOptions {
    SwarmOptions::new(to_value(method), to_value(bounds))
        .parameters(to_value(options))
        .popsize(to_value(popsize))
        .maxiter(to_value(maxiter))
        .init(to_value(init))
        .boundary(to_value(boundary))
        .target(to_value(target))
        .max_time(to_value(max_time))
        .keep_positions(to_value(keep_positions))
}

/// The Rust objective behind `fun`, if it is one.
fn rust_objective(fun: &Bound<'_, PyAny>, d: usize) -> Option<Arc<dyn Objective + Send + Sync>> {
    if let Ok(f) = fun.cast::<PyTestFunction>() {
        Some(Arc::new(f.get().function.with_dim(d)))
    } else if let Ok(o) = fun.cast::<PyObjective>() {
        Some(o.get().inner.clone())
    } else {
        None
    }
}

/// Runs one optimisation; `fbswarm.optimize.minimize` is the documented front end. Every
/// argument goes to the core's options builder as it is.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn _minimize<'py>(
    py: Python<'py>,
    fun: &Bound<'py, PyAny>,
    bounds: &Bound<'py, PyAny>,
    method: &Bound<'py, PyAny>,
    popsize: &Bound<'py, PyAny>,
    maxiter: &Bound<'py, PyAny>,
    seed: &Bound<'py, PyAny>,
    options: &Bound<'py, PyAny>,
    init: &Bound<'py, PyAny>,
    boundary: &Bound<'py, PyAny>,
    target: &Bound<'py, PyAny>,
    max_time: &Bound<'py, PyAny>,
    keep_positions: &Bound<'py, PyAny>,
    vectorized: &Bound<'py, PyAny>,
    callback: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyDict>> {
    let valid = builder(
        bounds,
        method,
        popsize,
        maxiter,
        options,
        init,
        boundary,
        target,
        max_time,
        keep_positions,
    )
    .seed(to_value(seed))
    .build()
    .map_err(to_py_err)?;
    let vectorized = vectorized.is_truthy()?;
    let callback = match callback {
        cb if cb.is_none() => None,
        cb if cb.is_callable() => {
            let call = py.import("fbswarm.optimize")?.getattr("_call_callback")?;
            Some((call.unbind(), cb.clone().unbind()))
        }
        cb => {
            return Err(invalid(
                "callback",
                format!(
                    "expected a callable, got {}",
                    cb.get_type()
                        .name()
                        .map(|n| n.to_string())
                        .unwrap_or_default()
                ),
            ))
        }
    };
    let name = valid.method_name();
    let d = valid.bounds().dim();
    let mut watch = Watch {
        callback,
        last_check: Instant::now(),
    };

    // A Rust objective: run with the GIL released.
    let rust = rust_objective(fun, d);
    let outcome = if let Some(obj) = rust {
        check_dim(obj.dim(), valid.bounds()).map_err(to_py_err)?;
        let swarm = Swarm::new(valid);
        let pool = super::pool()?;
        super::detached(py, || {
            swarm.run(
                |x, f| {
                    if obj.batch_is_parallel(x.len()) {
                        pool.install(|| obj.evaluate_batch(x, f));
                    } else {
                        obj.evaluate_batch(x, f);
                    }
                    Ok::<_, PyErr>(Flow::Continue)
                },
                |p| Python::attach(|py| watch.observe(py, p, false)),
            )
        })??
    } else {
        if !fun.is_callable() {
            return Err(invalid(
                "fun",
                "expected a callable or a built-in objective",
            ));
        }
        let m = valid.options().popsize;
        let swarm = Swarm::new(valid);
        swarm.run(
            |x, f| eval_python(py, fun, vectorized, m, d, x, f),
            |p| watch.observe(py, p, true),
        )?
    };
    outcome_dict(py, outcome, name)
}

/// Independent runs of a Rust objective, one per seed, spread over rayon's threads (each run
/// evaluates its population on the thread that runs it). Run k is bit-identical to
/// `_minimize` with `seeds[k]`. Ctrl-C ends every run still going with the best so far.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn _minimize_runs<'py>(
    py: Python<'py>,
    fun: &Bound<'py, PyAny>,
    bounds: &Bound<'py, PyAny>,
    method: &Bound<'py, PyAny>,
    popsize: &Bound<'py, PyAny>,
    maxiter: &Bound<'py, PyAny>,
    seeds: &Bound<'py, PyAny>,
    options: &Bound<'py, PyAny>,
    init: &Bound<'py, PyAny>,
    boundary: &Bound<'py, PyAny>,
    target: &Bound<'py, PyAny>,
    max_time: &Bound<'py, PyAny>,
    keep_positions: &Bound<'py, PyAny>,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    use rayon::prelude::*;
    use std::sync::atomic::{AtomicBool, Ordering};

    let valid = builder(
        bounds,
        method,
        popsize,
        maxiter,
        options,
        init,
        boundary,
        target,
        max_time,
        keep_positions,
    )
    .build()
    .map_err(to_py_err)?;
    let seeds = crate::swarm::seeds(&to_value(seeds)).map_err(to_py_err)?;
    let name = valid.method_name();
    let Some(obj) = rust_objective(fun, valid.bounds().dim()) else {
        return Err(invalid(
            "fun",
            "many runs at once need a built-in (Rust) objective",
        ));
    };
    check_dim(obj.dim(), valid.bounds()).map_err(to_py_err)?;
    let stop = AtomicBool::new(false);
    let pool = super::pool()?;
    let outcomes: Vec<Outcome> = super::detached(py, || {
        std::thread::scope(|scope| {
            let (done_tx, done_rx) = std::sync::mpsc::channel();
            let (valid, obj, seeds, stop) = (&valid, &obj, &seeds, &stop);
            let dim = valid.bounds().dim();
            let pool = &pool;
            let work = scope.spawn(move || {
                let out: Vec<Outcome> = pool.install(|| {
                    seeds
                        .par_iter()
                        .map(|&seed| {
                            let swarm = Swarm::new(valid.with_seed(seed));
                            let r: std::result::Result<Outcome, std::convert::Infallible> = swarm
                                .run(
                                    |x, f| {
                                        // Each run evaluates on its own thread: the runs are the
                                        // parallel work here.
                                        for (row, v) in x.chunks(dim).zip(f.iter_mut()) {
                                            *v = obj.evaluate(row);
                                        }
                                        Ok(Flow::Continue)
                                    },
                                    |_| {
                                        Ok(if stop.load(Ordering::Relaxed) {
                                            Flow::Stop(TerminationReason::Interrupted)
                                        } else {
                                            Flow::Continue
                                        })
                                    },
                                );
                            match r {
                                Ok(o) => o,
                                Err(never) => match never {},
                            }
                        })
                        .collect()
                });
                let _ = done_tx.send(());
                out
            });
            // Meanwhile this thread watches for Ctrl-C.
            while done_rx.recv_timeout(Duration::from_millis(20)).is_err() {
                if work.is_finished() {
                    break;
                }
                let interrupted = Python::attach(|py| match py.check_signals() {
                    Ok(()) => false,
                    Err(e) => {
                        // Re-raised after the runs return if it is not a KeyboardInterrupt.
                        let ki = e.is_instance_of::<PyKeyboardInterrupt>(py);
                        if !ki {
                            e.restore(py);
                        }
                        true
                    }
                });
                if interrupted {
                    stop.store(true, Ordering::Relaxed);
                }
            }
            work.join().expect("a run panicked")
        })
    })?;
    if let Some(e) = PyErr::take(py) {
        return Err(e);
    }
    outcomes
        .into_iter()
        .map(|o| outcome_dict(py, o, name))
        .collect()
}

/// λ(t) of QPSO/IQPSO for each t (eq 33 for "paper" and "continuous", linear for "linear").
#[pyfunction]
#[pyo3(signature = (t, n, w, a=super::Real::of(1.0), b=super::Real::of(0.5), kind=super::Arg::of("paper".to_string())),
    text_signature = "(t, n, w, a=1.0, b=0.5, kind='paper')")]
fn _lambda_schedule<'py>(
    py: Python<'py>,
    t: super::Arg<PyArrayLikeDyn<'py, f64, AllowTypeChange>>,
    n: super::Real,
    w: super::Real,
    a: super::Real,
    b: super::Real,
    kind: super::Arg<String>,
) -> PyResult<Bound<'py, PyAny>> {
    let (t, kind) = (t.get("t")?, kind.get("kind")?);
    let kind = kind.as_str();
    // A bool or None is not a number here (pyo3 would read True as 1.0).
    let (n, w, a, b) = (n.get("N")?, w.get("w")?, a.get("a")?, b.get("b")?);
    let schedule = Schedule::from_name(kind).map_err(|_| {
        invalid(
            "kind",
            format!("unknown schedule {kind:?}; expected \"paper\", \"continuous\" or \"linear\""),
        )
    })?;
    if !(n.is_finite() && n > 0.0) {
        return Err(invalid("N", format!("must be positive, got {n}")));
    }
    if schedule != Schedule::Linear && !(w > 0.0 && w < 1.0) {
        return Err(invalid("w", format!("must lie in (0, 1), got {w}")));
    }
    if !(a.is_finite() && b.is_finite()) {
        return Err(invalid("a", "a and b must be finite"));
    }
    let arr = t.as_array();
    if arr.ndim() == 0 {
        let v = *arr.iter().next().unwrap();
        return Ok(PyFloat::new(py, lambda(schedule, v, n, w, a, b)).into_any());
    }
    let out = arr.mapv(|v| lambda(schedule, v, n, w, a, b));
    Ok(out.into_pyarray(py).into_any())
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyTestFunction>()?;
    m.add_class::<PyObjective>()?;
    m.add_function(wrap_pyfunction!(_minimize, m)?)?;
    m.add_function(wrap_pyfunction!(_minimize_runs, m)?)?;
    m.add_function(wrap_pyfunction!(_lambda_schedule, m)?)?;
    Ok(())
}
