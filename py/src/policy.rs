//! `Policy`, `Decision` and `GridDiscretiser`: mbpolicy's memory-based selection, regression and
//! Q learning, with data points as numpy arrays.

use crate::arrays::array;
use crate::errors::policy_error;
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use std::path::PathBuf;

/// Continuous coordinates from a float64 numpy array or any sequence of numbers. A contiguous
/// array is copied under the GIL without registering a borrow (cheaper for a query of a few
/// numbers than the borrow itself).
fn floats(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<f64>> {
    if let Ok(a) = obj.cast::<PyArray1<f64>>()
        && a.is_aligned()
        && let Ok(v) = a.to_vec()
    {
        return Ok(v);
    }
    obj.extract::<Vec<f64>>().map_err(|_| {
        PyTypeError::new_err(format!(
            "{what}: expected a 1-D array or sequence of numbers"
        ))
    })
}

/// Categorical codes: bytes, a uint8 numpy array or any sequence of small ints; None for none.
fn codes(obj: Option<&Bound<'_, PyAny>>) -> PyResult<Vec<u8>> {
    let Some(obj) = obj else {
        return Ok(Vec::new());
    };
    if let Ok(b) = obj.cast::<PyBytes>() {
        return Ok(b.as_bytes().to_vec());
    }
    if let Ok(a) = obj.cast::<PyArray1<u8>>()
        && let Ok(v) = a.to_vec()
    {
        return Ok(v);
    }
    obj.extract::<Vec<u8>>().map_err(|_| {
        PyTypeError::new_err(
            "features: expected bytes, a uint8 array or a sequence of ints in 0..=255",
        )
    })
}

fn params_from(
    initial_q: f64,
    beta: f64,
    gamma: f64,
    neighbours: usize,
    delta: f64,
) -> mbpolicy::Params {
    mbpolicy::Params {
        initial_q,
        beta,
        gamma,
        neighbours,
        delta,
    }
}

/// A decision of a `Policy`: the primitive (label), the point that chose it, the points used in
/// the regression and the regressed subgoal parameters (`outcome`).
#[pyclass(frozen, module = "marblemaze")]
pub struct Decision {
    pub(crate) inner: mbpolicy::Decision,
}

#[pymethods]
impl Decision {
    /// The primitive type: the label of the nearest applicable point.
    #[getter]
    fn label(&self) -> u8 {
        self.inner.label
    }

    /// The nearest applicable point's id (row of the data given to the policy).
    #[getter]
    fn chosen(&self) -> u32 {
        self.inner.chosen.0
    }

    /// The state the decision was made in (where `Policy.update` changes Q).
    #[getter]
    fn state(&self) -> u64 {
        self.inner.state.0
    }

    /// The kernel regression of the neighbours' outcomes (equation 1), float64 array.
    #[getter]
    fn outcome<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.inner.outcome)
    }

    /// The points used in the regression, nearest first, as a dict of arrays: point, distance,
    /// scale, scaled_distance, kernel, weight.
    #[getter]
    fn neighbours<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let n = &self.inner.neighbours;
        let d = PyDict::new(py);
        d.set_item(
            "point",
            PyArray1::from_vec(py, n.iter().map(|x| x.point.0).collect()),
        )?;
        type Get = fn(&mbpolicy::Neighbour) -> f64;
        let cols: [(&str, Get); 5] = [
            ("distance", |x| x.distance),
            ("scale", |x| x.scale),
            ("scaled_distance", |x| x.scaled_distance),
            ("kernel", |x| x.kernel),
            ("weight", |x| x.weight),
        ];
        for (name, get) in cols {
            d.set_item(name, PyArray1::from_vec(py, n.iter().map(get).collect()))?;
        }
        Ok(d)
    }

    fn __repr__(&self) -> String {
        format!(
            "Decision(label={}, chosen={}, state={}, outcome={:?})",
            self.inner.label, self.inner.chosen.0, self.inner.state.0, self.inner.outcome
        )
    }
}

/// A policy's data points as the arrays the Rust side reads: (n, d) float64, (n, k) uint8 or none,
/// (n,) uint8 and (n, m) float64.
struct Data<'py> {
    continuous: PyReadonlyArray2<'py, f64>,
    features: Option<PyReadonlyArray2<'py, u8>>,
    labels: numpy::PyReadonlyArray1<'py, u8>,
    outcomes: PyReadonlyArray2<'py, f64>,
}

impl<'py> Data<'py> {
    /// The four arguments, each converted or refused by name.
    fn from_args(
        continuous: &Bound<'py, PyAny>,
        features: Option<&Bound<'py, PyAny>>,
        labels: &Bound<'py, PyAny>,
        outcomes: &Bound<'py, PyAny>,
    ) -> PyResult<Self> {
        Ok(Data {
            continuous: array(continuous, "continuous")?,
            features: features.map(|f| array(f, "features")).transpose()?,
            labels: array(labels, "labels")?,
            outcomes: array(outcomes, "outcomes")?,
        })
    }
}

/// The memory-based policy of the paper: data points (continuous part, categorical features,
/// label = primitive, outcome = subgoal parameters), an exact search index, a sparse Q table and
/// the parameters C (`initial_q`), beta, gamma, N (`neighbours`) and delta.
#[pyclass(module = "marblemaze")]
pub struct Policy {
    pub(crate) inner: mbpolicy::Policy,
}

impl Policy {
    #[allow(clippy::too_many_arguments)]
    fn build(
        py: Python<'_>,
        schema: mbpolicy::Schema,
        data: Data<'_>,
        params: mbpolicy::Params,
    ) -> PyResult<Self> {
        let Data {
            continuous,
            features,
            labels,
            outcomes,
        } = data;
        let x = continuous.as_array();
        let y = outcomes.as_array();
        let l = labels.as_array();
        let n = x.nrows();
        let f = features.as_ref().map(|f| f.as_array());
        let rows_of = |what: &str, rows: usize| {
            if rows == n {
                Ok(())
            } else {
                Err(crate::errors::PolicyError::new_err(format!(
                    "{what} has {rows} rows, continuous has {n}"
                )))
            }
        };
        rows_of("labels", l.len())?;
        rows_of("outcomes", y.nrows())?;
        if let Some(f) = &f {
            rows_of("features", f.nrows())?;
        }
        let mut db = mbpolicy::Database::new(schema);
        let no_features: [u8; 0] = [];
        for i in 0..n {
            let xi = x.row(i).to_vec();
            let yi = y.row(i).to_vec();
            let fi = f.as_ref().map(|f| f.row(i).to_vec());
            db.push(mbpolicy::DataPoint {
                continuous: &xi,
                features: fi.as_deref().unwrap_or(&no_features),
                label: l[i],
                outcome: &yi,
            })
            .map_err(|e| crate::errors::PolicyError::new_err(format!("data point {i}: {e}")))?;
        }
        py.detach(|| mbpolicy::Policy::new(db, params))
            .map(|inner| Policy { inner })
            .map_err(policy_error)
    }
}

#[pymethods]
impl Policy {
    /// A policy over data points: `continuous` (n, d) float64, `labels` (n,) uint8 (the primitive
    /// types), `outcomes` (n, m) float64 (the subgoal parameters), `features` (n, k) uint8 or None;
    /// `weights` (d numbers) and `feature_weight` define the distance. The defaults of the
    /// learning parameters are the paper's (tuned for cm, cm/s and degrees). Arrays of another
    /// dtype are converted when nothing is lost (float32, or int64 labels that fit uint8), else
    /// refused naming the argument.
    #[new]
    #[pyo3(signature = (continuous, labels, outcomes, weights, *, features = None, feature_weight = 1.0,
        initial_q = 0.0, beta = 1000.0, gamma = 0.1, neighbours = 3, delta = 10.0))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        continuous: &Bound<'_, PyAny>,
        labels: &Bound<'_, PyAny>,
        outcomes: &Bound<'_, PyAny>,
        weights: Vec<f64>,
        features: Option<&Bound<'_, PyAny>>,
        feature_weight: f64,
        initial_q: f64,
        beta: f64,
        gamma: f64,
        neighbours: usize,
        delta: f64,
    ) -> PyResult<Self> {
        let data = Data::from_args(continuous, features, labels, outcomes)?;
        let k = data.features.as_ref().map_or(0, |f| f.shape()[1]);
        let m = data.outcomes.shape()[1];
        let schema = mbpolicy::Schema::new(weights, k, feature_weight, m).map_err(policy_error)?;
        let params = params_from(initial_q, beta, gamma, neighbours, delta);
        Policy::build(py, schema, data, params)
    }

    /// The paper's global representation: continuous (x, y, vx, vy, angle_x, angle_y) weighted
    /// 100, 100, 1, 1, 1, 1, no features.
    #[staticmethod]
    #[pyo3(signature = (continuous, labels, outcomes, *, initial_q = 0.0, beta = 1000.0, gamma = 0.1,
        neighbours = 3, delta = 10.0))]
    #[allow(clippy::too_many_arguments)]
    fn paper_global(
        py: Python<'_>,
        continuous: &Bound<'_, PyAny>,
        labels: &Bound<'_, PyAny>,
        outcomes: &Bound<'_, PyAny>,
        initial_q: f64,
        beta: f64,
        gamma: f64,
        neighbours: usize,
        delta: f64,
    ) -> PyResult<Self> {
        let data = Data::from_args(continuous, None, labels, outcomes)?;
        let schema = mbpolicy::Schema::paper_global(data.outcomes.shape()[1]);
        let params = params_from(initial_q, beta, gamma, neighbours, delta);
        Policy::build(py, schema, data, params)
    }

    /// The paper's local representation: continuous (v_forward, v_left, angle_forward,
    /// angle_left) weighted 10, 10, 1, 1, and four features (forward, left, reverse, right).
    #[staticmethod]
    #[pyo3(signature = (continuous, features, labels, outcomes, *, initial_q = 0.0, beta = 1000.0,
        gamma = 0.1, neighbours = 3, delta = 10.0))]
    #[allow(clippy::too_many_arguments)]
    fn paper_local(
        py: Python<'_>,
        continuous: &Bound<'_, PyAny>,
        features: &Bound<'_, PyAny>,
        labels: &Bound<'_, PyAny>,
        outcomes: &Bound<'_, PyAny>,
        initial_q: f64,
        beta: f64,
        gamma: f64,
        neighbours: usize,
        delta: f64,
    ) -> PyResult<Self> {
        let data = Data::from_args(continuous, Some(features), labels, outcomes)?;
        let schema = mbpolicy::Schema::paper_local(data.outcomes.shape()[1]);
        let params = params_from(initial_q, beta, gamma, neighbours, delta);
        Policy::build(py, schema, data, params)
    }

    /// Read a policy written by `save`.
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        py.detach(|| mbpolicy::Policy::load(&path))
            .map(|inner| Policy { inner })
            .map_err(policy_error)
    }

    /// Write the policy (data, Q table, parameters) to `path` atomically.
    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        let inner = &self.inner;
        py.detach(|| inner.save(&path)).map_err(policy_error)
    }

    /// Select a primitive and regress its subgoal for the query (`continuous`, `features`) in
    /// discretised state `state`; only labels in `applicable` (all when None), never
    /// `locked_out`, never the points in `excluding`. None when no point is applicable.
    #[pyo3(signature = (continuous, features = None, state = 0, *, applicable = None, locked_out = None,
        excluding = None))]
    #[allow(clippy::too_many_arguments)]
    fn decide(
        &mut self,
        continuous: &Bound<'_, PyAny>,
        features: Option<&Bound<'_, PyAny>>,
        state: u64,
        applicable: Option<Vec<u8>>,
        locked_out: Option<u8>,
        excluding: Option<Vec<u32>>,
    ) -> PyResult<Option<Decision>> {
        let x = floats(continuous, "continuous")?;
        let f = codes(features)?;
        let excluded: Vec<mbpolicy::PointId> = excluding
            .unwrap_or_default()
            .into_iter()
            .map(mbpolicy::PointId)
            .collect();
        let mut q = mbpolicy::Query::new(&x, &f, mbpolicy::StateKey(state))
            .locked_out(locked_out)
            .excluding(&excluded);
        if let Some(labels) = applicable {
            q = q.applicable(mbpolicy::LabelSet::from_labels(&labels).map_err(policy_error)?);
        }
        Ok(self
            .inner
            .decide(&q)
            .map_err(policy_error)?
            .map(|inner| Decision { inner }))
    }

    /// `decide` for every row of `continuous` (n, d) (with `features` (n, k) and `states` (n,)),
    /// without the GIL: (labels (n,) int16, -1 where nothing was applicable; outcomes (n, m)
    /// float64, NaN there). For maps of a policy over many states.
    #[pyo3(signature = (continuous, features = None, states = None))]
    #[allow(clippy::type_complexity)]
    fn decide_many<'py>(
        &mut self,
        py: Python<'py>,
        continuous: &Bound<'py, PyAny>,
        features: Option<&Bound<'py, PyAny>>,
        states: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<(Bound<'py, PyArray1<i16>>, Bound<'py, numpy::PyArray2<f64>>)> {
        let continuous: PyReadonlyArray2<'py, f64> = array(continuous, "continuous")?;
        let features: Option<PyReadonlyArray2<'py, u8>> =
            features.map(|f| array(f, "features")).transpose()?;
        let states: Option<numpy::PyReadonlyArray1<'py, u64>> =
            states.map(|s| array(s, "states")).transpose()?;
        let x = continuous.as_array().as_standard_layout().into_owned();
        let n = x.nrows();
        let f = match &features {
            Some(f) => f.as_array().as_standard_layout().into_owned(),
            None => numpy::ndarray::Array2::zeros((n, 0)),
        };
        // Before anything is sized by n: a zero-column array of 2^40 rows costs numpy nothing.
        let schema = self.inner.database().schema();
        if x.ncols() != schema.dim() || f.ncols() != schema.feature_count() {
            return Err(crate::errors::PolicyError::new_err(format!(
                "decide_many: the policy takes {} continuous and {} feature columns, got {} and {}",
                schema.dim(),
                schema.feature_count(),
                x.ncols(),
                f.ncols()
            )));
        }
        let m = schema.outcome_dim();
        if n.checked_mul(m).is_none() {
            return Err(crate::errors::PolicyError::new_err(format!(
                "decide_many: {n} rows of {m} outcomes do not fit in memory"
            )));
        }
        let state_rows = states.as_ref().map_or(n, |s| s.as_array().len());
        if f.nrows() != n || state_rows != n {
            return Err(crate::errors::PolicyError::new_err(format!(
                "decide_many: continuous has {n} rows, features {} and states {state_rows}",
                f.nrows(),
            )));
        }
        let s: Vec<u64> = match &states {
            Some(s) => s.as_array().to_vec(),
            None => vec![0; n],
        };
        let policy = &mut self.inner;
        let result: Result<(Vec<i16>, Vec<f64>), mbpolicy::Error> = py.detach(|| {
            let mut labels = Vec::with_capacity(n);
            let mut outcomes = Vec::with_capacity(n * m);
            let mut d = mbpolicy::Decision::default();
            // Both copies are in standard layout, so each row is a slice of one buffer: no
            // allocation per query (two per row cost ~40 ns, a third of a one-point decision).
            let (xs, fs) = (x.as_slice().unwrap_or(&[]), f.as_slice().unwrap_or(&[]));
            let (d_x, d_f) = (x.ncols(), f.ncols());
            for (i, &si) in s.iter().enumerate() {
                let xi = xs.get(i * d_x..(i + 1) * d_x).unwrap_or(&[]);
                let fi = fs.get(i * d_f..(i + 1) * d_f).unwrap_or(&[]);
                let q = mbpolicy::Query::new(xi, fi, mbpolicy::StateKey(si));
                if policy.decide_into(&q, &mut d)? {
                    labels.push(i16::from(d.label));
                    outcomes.extend_from_slice(&d.outcome);
                } else {
                    labels.push(-1);
                    outcomes.extend(std::iter::repeat_n(f64::NAN, m));
                }
            }
            Ok((labels, outcomes))
        });
        let (labels, outcomes) = result.map_err(policy_error)?;
        Ok((
            PyArray1::from_vec(py, labels),
            PyArray1::from_vec(py, outcomes).reshape([n, m])?,
        ))
    }

    /// Equation 3 for every point `decision` used, with reward `reward` and the next state's
    /// value from `next`: a `Decision` made there, a number, or None for a terminal state (a hole
    /// or the goal). Returns the target r + gamma V(next).
    #[pyo3(signature = (decision, reward, next = None))]
    fn update(
        &mut self,
        decision: &Decision,
        reward: f64,
        next: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<f64> {
        let result = match next {
            None => self
                .inner
                .update(&decision.inner, reward, mbpolicy::Next::Terminal),
            Some(obj) => {
                if let Ok(d) = obj.cast::<Decision>() {
                    self.inner.update(
                        &decision.inner,
                        reward,
                        mbpolicy::Next::Decision(&d.get().inner),
                    )
                } else if let Ok(v) = obj.extract::<f64>() {
                    self.inner
                        .update(&decision.inner, reward, mbpolicy::Next::Value(v))
                } else {
                    return Err(PyTypeError::new_err(
                        "next: expected a Decision, a number or None (terminal)",
                    ));
                }
            }
        };
        result.map_err(policy_error)
    }

    /// Q(state, point).
    fn q_value(&self, state: u64, point: u32) -> f64 {
        self.inner
            .q_value(mbpolicy::StateKey(state), mbpolicy::PointId(point))
    }

    /// The expected max Q of the state `decision` was made in (equation 3's V).
    fn expected_value(&self, decision: &Decision) -> f64 {
        self.inner.expected_value(&decision.inner)
    }

    /// Number of data points.
    fn __len__(&self) -> usize {
        self.inner.database().len()
    }

    /// The learning parameters as a dict: initial_q, beta, gamma, neighbours, delta.
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let p = self.inner.params();
        let d = PyDict::new(py);
        d.set_item("initial_q", p.initial_q)?;
        d.set_item("beta", p.beta)?;
        d.set_item("gamma", p.gamma)?;
        d.set_item("neighbours", p.neighbours)?;
        d.set_item("delta", p.delta)?;
        Ok(d)
    }

    /// Number of (state, point) pairs with a Q value of their own.
    #[getter]
    fn q_entries(&self) -> usize {
        self.inner.q_table().entry_count()
    }
}

/// A grid over a continuous state giving the integer state keys Q is stored under.
#[pyclass(frozen, module = "marblemaze")]
pub struct GridDiscretiser {
    inner: mbpolicy::GridDiscretiser,
}

#[pymethods]
impl GridDiscretiser {
    /// A grid over `axes` (a list of (lower, upper, cells)), followed by `codes` categorical codes.
    #[new]
    #[pyo3(signature = (axes, codes = 0))]
    fn new(axes: Vec<(f64, f64, u32)>, codes: usize) -> PyResult<Self> {
        let axes = axes
            .into_iter()
            .map(|(l, u, c)| mbpolicy::GridAxis::new(l, u, c))
            .collect();
        mbpolicy::GridDiscretiser::new(axes, codes)
            .map(|inner| GridDiscretiser { inner })
            .map_err(policy_error)
    }

    /// The key of a state (with its categorical `codes` when the grid has some).
    #[pyo3(signature = (state, codes = None))]
    fn key(&self, state: Vec<f64>, codes: Option<Vec<u8>>) -> PyResult<u64> {
        let c = codes.unwrap_or_default();
        self.inner
            .key_with_codes(&state, &c)
            .map(|k| k.0)
            .map_err(policy_error)
    }

    /// The cell index of a state along each axis.
    fn cells(&self, state: Vec<f64>) -> PyResult<Vec<u64>> {
        self.inner.cells(&state).map_err(policy_error)
    }
}
