//! Integration tests of mbpolicy, compiled as one binary.
//!
//! - `reference`: the naive scan the index is checked against.
//! - `equivalence`: property tests, index versus reference.
//! - `learning`: equations 1-3 on hand-made cases with known numbers.
//! - `grid`: the state discretiser.
//! - `persistence`: save/load round trips and every kind of bad file.
//! - `validation`: parameters and inputs rejected with errors naming them.

mod equivalence;
mod grid;
mod learning;
mod persistence;
mod reference;
mod validation;
