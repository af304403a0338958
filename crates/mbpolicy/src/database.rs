//! The memory: data points with a continuous part, categorical features, a label and an outcome.

use crate::error::{Error, Result, check_coordinates, check_finite, check_len};

/// A label: the type of primitive a data point records (the caller's own numbering).
pub type Label = u8;

/// Labels must be below this bound, so that a set of labels fits one machine word.
pub const MAX_LABELS: usize = 64;

/// Categorical feature vectors have at most this many elements.
pub const MAX_FEATURES: usize = 16;

/// The most outcome values a point may carry: far above any subgoal's few parameters, and
/// low enough that a file or a caller naming a huge count gets an error rather than an
/// allocation that cannot succeed.
pub const MAX_OUTCOME_DIM: usize = 4096;

/// The identity of a data point: its position in insertion order.
#[derive(
    Debug,
    Clone,
    Copy,
    Default,
    PartialEq,
    Eq,
    PartialOrd,
    Ord,
    Hash,
    serde::Serialize,
    serde::Deserialize,
)]
pub struct PointId(pub u32);

impl PointId {
    /// The id as an index into per-point slices (such as a point mask).
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

/// A set of labels (the applicability mask of the paper's Section II-A).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
pub struct LabelSet(pub u64);

impl LabelSet {
    /// No label.
    pub const EMPTY: LabelSet = LabelSet(0);
    /// Every label.
    pub const ALL: LabelSet = LabelSet(u64::MAX);

    /// The set holding exactly these labels; an error names a label out of range.
    pub fn from_labels(labels: &[Label]) -> Result<Self> {
        let mut set = Self::EMPTY;
        for &l in labels {
            set = set.with(l)?;
        }
        Ok(set)
    }

    /// This set with `label` added.
    pub fn with(self, label: Label) -> Result<Self> {
        check_label(label)?;
        Ok(LabelSet(self.0 | (1u64 << label)))
    }

    /// This set with `label` removed (labels out of range are in no set, so removing them is a no-op).
    pub fn without(self, label: Label) -> Self {
        if (label as usize) < MAX_LABELS {
            LabelSet(self.0 & !(1u64 << label))
        } else {
            self
        }
    }

    /// Whether `label` is in the set.
    pub fn contains(self, label: Label) -> bool {
        (label as usize) < MAX_LABELS && self.0 & (1u64 << label) != 0
    }

    /// Whether the set is empty.
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// The labels in the set, ascending.
    pub fn iter(self) -> impl Iterator<Item = Label> {
        let mut bits = self.0;
        std::iter::from_fn(move || {
            if bits == 0 {
                None
            } else {
                let l = bits.trailing_zeros() as Label;
                bits &= bits - 1;
                Some(l)
            }
        })
    }
}

pub(crate) fn check_label(label: Label) -> Result<()> {
    if (label as usize) < MAX_LABELS {
        Ok(())
    } else {
        Err(Error::LabelOutOfRange {
            label: label as usize,
            max: MAX_LABELS,
        })
    }
}

/// How data points are compared: the weighted distance of Section II-A.
///
/// The squared distance between a point (x, c) and a query (q, f) is
///
/// d² = Σ_j w_j (x_j − q_j)² + w_f · ((K − m) / K)²
///
/// where the second term is the local feature difference: K categorical features, m of them
/// equal. It is 0 when all match and 1 when none do (the paper's text states this inverted; the
/// distance must grow as situations differ). The feature difference enters like one more
/// coordinate of the Euclidean distance, so its weight multiplies its square.
///
/// The crate is unit-agnostic; the paper tuned its weights, δ and β for centimetres, cm/s and
/// degrees, so build continuous parts in those units when using the paper's parameters.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(try_from = "SchemaFields")]
pub struct Schema {
    weights: Vec<f64>,
    feature_count: usize,
    feature_weight: f64,
    outcome_dim: usize,
}

/// A schema as read, checked by [`Schema::new`] before it becomes one (negative weights would
/// break the search's pruning bounds).
#[derive(serde::Deserialize)]
struct SchemaFields {
    weights: Vec<f64>,
    feature_count: usize,
    feature_weight: f64,
    outcome_dim: usize,
}

impl TryFrom<SchemaFields> for Schema {
    type Error = Error;

    fn try_from(f: SchemaFields) -> Result<Self> {
        Schema::new(f.weights, f.feature_count, f.feature_weight, f.outcome_dim)
    }
}

impl Schema {
    /// A schema with one weight per continuous dimension, `feature_count` categorical features
    /// (0 for none) weighted by `feature_weight`, and outcomes of `outcome_dim` numbers.
    ///
    /// Weights must be finite and ≥ 0; there must be at least one continuous dimension or one
    /// feature.
    pub fn new(
        weights: Vec<f64>,
        feature_count: usize,
        feature_weight: f64,
        outcome_dim: usize,
    ) -> Result<Self> {
        if let Some(i) = weights.iter().position(|w| !(w.is_finite() && *w >= 0.0)) {
            return Err(Error::InvalidParameter {
                name: "weights",
                value: format!("weights[{i}] = {}", weights[i]),
                reason: "every weight must be finite and ≥ 0",
            });
        }
        if feature_count > MAX_FEATURES {
            return Err(Error::InvalidParameter {
                name: "feature_count",
                value: feature_count.to_string(),
                reason: "at most MAX_FEATURES (16) categorical features",
            });
        }
        if !(feature_weight.is_finite() && feature_weight >= 0.0) {
            return Err(Error::InvalidParameter {
                name: "feature_weight",
                value: feature_weight.to_string(),
                reason: "the feature weight must be finite and ≥ 0",
            });
        }
        check_outcome_dim(outcome_dim)?;
        if weights.is_empty() && feature_count == 0 {
            return Err(Error::InvalidParameter {
                name: "weights",
                value: "[]".into(),
                reason: "a schema needs a continuous dimension or a categorical feature",
            });
        }
        Ok(Self {
            weights,
            feature_count,
            feature_weight,
            outcome_dim,
        })
    }

    /// The paper's global representation (its outcome size is checked when a policy is built
    /// over it): continuous (x, y, vx, vy, θx, θy) weighted
    /// 100, 100, 1, 1, 1, 1 (position / velocity / tilt angles), no categorical features.
    pub fn paper_global(outcome_dim: usize) -> Self {
        Self {
            weights: vec![100.0, 100.0, 1.0, 1.0, 1.0, 1.0],
            feature_count: 0,
            feature_weight: 0.0,
            outcome_dim,
        }
    }

    /// The paper's local representation: continuous (v_forward, v_left, θ_forward, θ_left) in the
    /// frame of the desired movement direction, weighted 10, 10, 1, 1 (velocity / board angles),
    /// and four categorical features (forward, left, reverse, right) with weight 1.
    pub fn paper_local(outcome_dim: usize) -> Self {
        Self {
            weights: vec![10.0, 10.0, 1.0, 1.0],
            feature_count: 4,
            feature_weight: 1.0,
            outcome_dim,
        }
    }

    /// Number of continuous dimensions.
    pub fn dim(&self) -> usize {
        self.weights.len()
    }

    /// The weight of each continuous dimension.
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// Number of categorical features.
    pub fn feature_count(&self) -> usize {
        self.feature_count
    }

    /// Weight of the feature-difference term.
    pub fn feature_weight(&self) -> f64 {
        self.feature_weight
    }

    /// Number of outcome values per point (the subgoal parameters).
    pub fn outcome_dim(&self) -> usize {
        self.outcome_dim
    }

    /// The feature-difference term w_f · ((K − m)/K)² for `mismatches` = K − m.
    pub fn feature_term(&self, mismatches: usize) -> f64 {
        if self.feature_count == 0 {
            0.0
        } else {
            let f = mismatches as f64 / self.feature_count as f64;
            self.feature_weight * f * f
        }
    }

    /// The squared distance d² between a point and a query (see the type's docs).
    ///
    /// Lengths are not checked here; [`crate::Policy`] checks them once per query.
    pub fn squared_distance(&self, x: &[f64], c: &[u8], q: &[f64], f: &[u8]) -> f64 {
        let mut d2 = 0.0;
        for j in 0..self.weights.len() {
            let t = x[j] - q[j];
            d2 += self.weights[j] * (t * t);
        }
        let mismatches = c.iter().zip(f).filter(|(a, b)| a != b).count();
        d2 + self.feature_term(mismatches)
    }
}

/// One data point as handed in: an observed (or practised) primitive performance.
#[derive(Debug, Clone, Copy)]
pub struct DataPoint<'a> {
    /// The continuous part of the state when the primitive started (weighted dimensions).
    pub continuous: &'a [f64],
    /// The categorical local features (compared for equality), one code per feature.
    pub features: &'a [u8],
    /// The primitive type performed.
    pub label: Label,
    /// The outcome to regress: the subgoal parameters.
    pub outcome: &'a [f64],
}

/// The database of data points, stored as flat arrays (one row per point).
#[derive(Debug, Clone, PartialEq)]
pub struct Database {
    schema: Schema,
    continuous: Vec<f64>,
    features: Vec<u8>,
    labels: Vec<Label>,
    outcomes: Vec<f64>,
}

impl Database {
    /// An empty database with this schema.
    pub fn new(schema: Schema) -> Self {
        Self {
            schema,
            continuous: Vec::new(),
            features: Vec::new(),
            labels: Vec::new(),
            outcomes: Vec::new(),
        }
    }

    /// Adds a point; lengths, finiteness and the label are checked.
    pub fn push(&mut self, point: DataPoint<'_>) -> Result<PointId> {
        let s = &self.schema;
        check_len("continuous", s.dim(), point.continuous.len())?;
        check_len("features", s.feature_count(), point.features.len())?;
        check_len("outcome", s.outcome_dim(), point.outcome.len())?;
        check_coordinates("continuous", point.continuous)?;
        check_finite("outcome", point.outcome)?;
        check_label(point.label)?;
        if self.labels.len() >= u32::MAX as usize {
            return Err(Error::DatabaseFull {
                max: u32::MAX as usize,
            });
        }
        let id = PointId(self.labels.len() as u32);
        self.continuous.extend_from_slice(point.continuous);
        self.features.extend_from_slice(point.features);
        self.labels.push(point.label);
        self.outcomes.extend_from_slice(point.outcome);
        Ok(id)
    }

    /// The schema.
    pub fn schema(&self) -> &Schema {
        &self.schema
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.labels.len()
    }

    /// Whether there are no points.
    pub fn is_empty(&self) -> bool {
        self.labels.is_empty()
    }

    /// Checks that `id` names a point.
    pub fn check_point(&self, id: PointId) -> Result<()> {
        if id.index() < self.len() {
            Ok(())
        } else {
            Err(Error::UnknownPoint {
                point: id.0,
                len: self.len(),
            })
        }
    }

    /// The continuous part of point `id`. Panics if `id` is not a point of this database.
    pub fn continuous(&self, id: PointId) -> &[f64] {
        let d = self.schema.dim();
        &self.continuous[id.index() * d..(id.index() + 1) * d]
    }

    /// The categorical features of point `id`. Panics if `id` is not a point of this database.
    pub fn features(&self, id: PointId) -> &[u8] {
        let k = self.schema.feature_count();
        &self.features[id.index() * k..(id.index() + 1) * k]
    }

    /// The label of point `id`. Panics if `id` is not a point of this database.
    pub fn label(&self, id: PointId) -> Label {
        self.labels[id.index()]
    }

    /// The outcome of point `id`. Panics if `id` is not a point of this database.
    pub fn outcome(&self, id: PointId) -> &[f64] {
        let m = self.schema.outcome_dim();
        &self.outcomes[id.index() * m..(id.index() + 1) * m]
    }

    /// All labels, indexed by point.
    pub fn labels(&self) -> &[Label] {
        &self.labels
    }

    /// The labels that occur in the database.
    pub fn label_set(&self) -> LabelSet {
        LabelSet(self.labels.iter().fold(0u64, |acc, &l| acc | (1u64 << l)))
    }

    /// Every point id, ascending.
    pub fn ids(&self) -> impl Iterator<Item = PointId> + '_ {
        (0..self.len() as u32).map(PointId)
    }
}

/// [`MAX_OUTCOME_DIM`], for [`Schema::new`] and for policies over the paper's schemas.
pub(crate) fn check_outcome_dim(outcome_dim: usize) -> Result<()> {
    if outcome_dim > MAX_OUTCOME_DIM {
        return Err(Error::InvalidParameter {
            name: "outcome_dim",
            value: outcome_dim.to_string(),
            reason: "at most MAX_OUTCOME_DIM (4096) outcome values",
        });
    }
    Ok(())
}
