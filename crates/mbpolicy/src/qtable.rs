//! Sparse Q values Q(s, x_i): one row per visited state, holding only the points updated there.

use std::collections::HashMap;

use crate::database::PointId;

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

/// Q(s, x_i), stored sparsely: a (state, point) pair never updated holds the initial value C.
///
/// Memory grows with the states visited and the points updated there, not with the size of
/// the state grid or of the database.
#[derive(Debug, Clone, PartialEq)]
pub struct QTable {
    initial: f64,
    rows: HashMap<StateKey, Vec<(u32, f64)>>,
    /// Bumped on every change of a row, so that caches of scale factors know when to refresh.
    generation: u64,
}

impl QTable {
    /// An empty table whose every value is `initial` (C).
    pub fn new(initial: f64) -> Self {
        Self {
            initial,
            rows: HashMap::new(),
            generation: 0,
        }
    }

    /// The initial value C.
    pub fn initial(&self) -> f64 {
        self.initial
    }

    /// Q(s, x).
    pub fn get(&self, state: StateKey, point: PointId) -> f64 {
        self.rows
            .get(&state)
            .and_then(|row| {
                row.binary_search_by_key(&point.0, |e| e.0)
                    .ok()
                    .map(|i| row[i].1)
            })
            .unwrap_or(self.initial)
    }

    /// Sets Q(s, x) (the value must be finite; [`crate::Policy::update`] guarantees it).
    pub fn set(&mut self, state: StateKey, point: PointId, value: f64) {
        let row = self.rows.entry(state).or_default();
        match row.binary_search_by_key(&point.0, |e| e.0) {
            Ok(i) => row[i].1 = value,
            Err(i) => row.insert(i, (point.0, value)),
        }
        self.generation = self.generation.wrapping_add(1);
    }

    /// The stored entries of state `s`, ascending by point (absent points hold C).
    pub fn row(&self, state: StateKey) -> &[(u32, f64)] {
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

    pub(crate) fn insert_row(&mut self, state: StateKey, row: Vec<(u32, f64)>) {
        self.rows.insert(state, row);
        self.generation = self.generation.wrapping_add(1);
    }
}
