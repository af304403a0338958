//! # mbpolicy
//!
//! Memory-based learning of primitive selection and subgoal generation, after Bentivegna,
//! Atkeson and Cheng, "Learning Similar Tasks From Observation and Practice" (Sections II-A
//! and III). mbpolicy knows nothing of mazes: it works on plain slices.
//!
//! Three types matter:
//! - [`Database`]: data points, each a continuous part (weighted dimensions), categorical
//!   features (compared for equality), a [`Label`] (the primitive type) and an outcome vector
//!   (the subgoal parameters). Its [`Schema`] defines the distance.
//! - [`Policy`]: the database with an exact search index, the sparse [`QTable`] and the
//!   [`Params`]. [`Policy::decide`] answers a [`Query`] with a [`Decision`]: the primitive of
//!   the nearest applicable point, its N nearest points and the kernel regression of equation 1,
//!   every distance scaled by Q as in equation 2. [`Policy::update`] applies equation 3.
//! - [`GridDiscretiser`]: turns a continuous global state into the [`StateKey`] under which Q
//!   is stored (GG, LG); for LL the caller encodes the local state into a key itself.
//!
//! Units: the crate is unit-agnostic, but the paper tuned its weights, δ and β for positions in
//! cm, velocities in cm/s and angles in degrees, with rewards in cm and s. Build queries in those
//! units when using the defaults.
//!
//! ```
//! use mbpolicy::{DataPoint, Database, LabelSet, Next, Params, PointId, Policy, Query, Schema, StateKey};
//!
//! // Local representation: (v_forward, v_left, θ_forward, θ_left) and four direction features.
//! let mut db = Database::new(Schema::paper_local(2));
//! db.push(DataPoint { continuous: &[3.0, 0.0, 2.0, 0.0], features: &[1, 0, 1, 2], label: 0, outcome: &[4.0, 1.0] })?;
//! db.push(DataPoint { continuous: &[3.5, 0.2, 2.5, 0.0], features: &[1, 0, 1, 2], label: 0, outcome: &[6.0, 1.0] })?;
//! db.push(DataPoint { continuous: &[0.0, 0.0, 0.0, 0.0], features: &[3, 3, 1, 1], label: 4, outcome: &[0.0, 0.0] })?;
//! let mut policy = Policy::new(db, Params::default())?;
//!
//! let s = StateKey(17); // the caller's discretised state
//! let query = Query::new(&[3.2, 0.1, 2.2, 0.0], &[1, 0, 1, 2], s)
//!     .applicable(LabelSet::from_labels(&[0, 4])?)
//!     .excluding(&[PointId(1)]); // used last time
//! let d = policy.decide(&query)?.expect("a point is applicable");
//! assert_eq!(d.label, 0);
//! assert_eq!(d.chosen, PointId(0));
//! assert_eq!(d.outcome, vec![4.0, 1.0]); // the only usable point of label 0
//!
//! // After performing the primitive: reward r, and the hole (terminal) as next state.
//! policy.update(&d, -50_000.0, Next::Terminal)?;
//! assert!(policy.q_value(s, PointId(0)) < 0.0);
//! # Ok::<(), mbpolicy::Error>(())
//! ```

#![deny(missing_docs)]

mod database;
mod error;
mod grid;
mod index;
mod memory;
mod params;
mod persist;
mod policy;
mod qtable;
mod scan;

pub use database::{
    DataPoint, Database, Label, LabelSet, MAX_FEATURES, MAX_LABELS, MAX_OUTCOME_DIM, PointId,
    Schema,
};
pub use error::{Error, Result};
pub use grid::{GridAxis, GridDiscretiser};
pub use params::Params;
pub use persist::{FORMAT_VERSION, MAGIC, read_file, replace_file, write_atomic};
pub use policy::{Decision, Neighbour, Next, Policy, Query};
pub use qtable::{QEntry, QTable, StateKey};

/// N may not exceed this (the regression's neighbour lists are fixed-size buffers).
pub const MAX_NEIGHBOURS: usize = 64;
/// The largest magnitude of a point's or a query's coordinate, about √f64::MAX / 2: the
/// square of the difference of two coordinates then stays finite, so a dimension of weight 0
/// adds 0 to a distance, never 0 · ∞ = NaN.
pub const MAX_COORDINATE: f64 = 6.7e153;

/// The exponent of the scale factor exp((C − Q)/β) is clamped to ±this, so that even absurd Q
/// values give finite, non-zero scale factors (no ∞ · 0 = NaN distances).
pub const SCALE_EXPONENT_LIMIT: f64 = 300.0;

/// Helpers shared by the unit tests.
#[cfg(test)]
pub(crate) mod testutil {
    /// A small deterministic generator: each call `next(m)` returns a value in `0..m` from a
    /// 64-bit linear congruential sequence started at `seed` (its high bits).
    pub fn lcg(mut seed: u64) -> impl FnMut(u64) -> u64 {
        move |m| {
            seed = seed
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (seed >> 33) % m
        }
    }
}
