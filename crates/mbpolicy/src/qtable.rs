//! Sparse Q values Q(s, x_i): one row per visited state, holding only the points updated there,
//! each with its scale factor of equation 2 already computed.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

use crate::database::PointId;
use crate::error::{Error, Result};
use crate::params::Params;

/// The key of a state s in the Q table, computed by the caller: a discretised global state
/// (see [`crate::GridDiscretiser`]) for the GG and LG conditions, or an encoded local state for LL.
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
pub struct StateKey(pub u64);

/// A multiplicative hash for state keys: one multiply instead of SipHash's rounds, because the
/// Q row is looked up on every decision. Keys come from the caller's own discretisation, not
/// from an adversary, so hash flooding is not a concern here.
#[derive(Default)]
pub(crate) struct KeyHasher(u64);

impl Hasher for KeyHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(b as u64);
        }
    }
    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(5) ^ v).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    }
}

type KeyMap<V> = HashMap<StateKey, V, BuildHasherDefault<KeyHasher>>;

/// One stored Q value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QEntry {
    /// The data point x_i.
    pub point: PointId,
    /// Q(s, x_i).
    pub value: f64,
    /// The squared scale factor exp((C − Q)/β)², kept so decisions never call `exp`.
    pub(crate) scale2: f64,
    /// Its f32 bounds for the flat scan's AVX2 pre-filter (see `scan::scale_bounds`; (0, 0) on
    /// a CPU that does not run that pass), kept so a state change only copies them: rounded
    /// there, they were most of its cost.
    pub(crate) scale2_f32: (f32, f32),
}

/// Q(s, x_i), stored sparsely: a (state, point) pair never updated holds the initial value C.
///
/// Memory grows with the states visited and the points updated there, not with the size of
/// the state grid or of the database.
#[derive(Debug, Clone)]
pub struct QTable {
    params: Params,
    rows: KeyMap<Vec<QEntry>>,
    /// Bumped on every change, so that caches of scale factors know when to refresh.
    generation: u64,
}

impl PartialEq for QTable {
    fn eq(&self, other: &Self) -> bool {
        self.params.initial_q == other.params.initial_q
            && self.params.beta == other.params.beta
            && self.rows == other.rows
    }
}

impl QTable {
    /// An empty table for these parameters: every value is C (`initial_q`), and β sets the
    /// scale factors cached with each value.
    pub fn new(params: &Params) -> Self {
        Self {
            params: *params,
            rows: KeyMap::default(),
            generation: 0,
        }
    }

    /// The initial value C.
    pub fn initial(&self) -> f64 {
        self.params.initial_q
    }

    /// The β the cached scale factors were computed with.
    pub fn beta(&self) -> f64 {
        self.params.beta
    }

    /// Q(s, x).
    pub fn get(&self, state: StateKey, point: PointId) -> f64 {
        self.rows
            .get(&state)
            .and_then(|row| {
                row.binary_search_by_key(&point, |e| e.point)
                    .ok()
                    .map(|i| row[i].value)
            })
            .unwrap_or(self.params.initial_q)
    }

    /// Sets Q(s, x); a NaN or infinite value is refused. Whether `point` exists is checked
    /// when the table meets a database ([`crate::Policy::with_q_table`], saving, loading).
    pub fn set(&mut self, state: StateKey, point: PointId, value: f64) -> Result<()> {
        if !value.is_finite() {
            return Err(Error::NotFiniteValue {
                what: "q value",
                value,
            });
        }
        let g = self.params.scale_factor(value);
        let e = QEntry {
            point,
            value,
            scale2: g * g,
            scale2_f32: crate::scan::scale_bounds(g * g),
        };
        let row = self.rows.entry(state).or_default();
        match row.binary_search_by_key(&point, |e| e.point) {
            Ok(i) => row[i] = e,
            Err(i) => row.insert(i, e),
        }
        self.generation = self.generation.wrapping_add(1);
        Ok(())
    }

    /// The stored entries of state `s`, ascending by point (absent points hold C).
    pub fn row(&self, state: StateKey) -> &[QEntry] {
        self.rows.get(&state).map(Vec::as_slice).unwrap_or(&[])
    }

    /// Number of states with at least one stored entry.
    pub fn state_count(&self) -> usize {
        self.rows.len()
    }

    /// Number of stored (state, point) entries.
    pub fn entry_count(&self) -> usize {
        self.rows.values().map(Vec::len).sum()
    }

    /// All states with stored entries, ascending (for deterministic files).
    pub fn states(&self) -> Vec<StateKey> {
        let mut keys: Vec<StateKey> = self.rows.keys().copied().collect();
        keys.sort_unstable();
        keys
    }

    /// Forgets every learnt value (all back to C).
    pub fn clear(&mut self) {
        self.rows.clear();
        self.generation = self.generation.wrapping_add(1);
    }

    pub(crate) fn generation(&self) -> u64 {
        self.generation
    }
}
