//! physics (being written)
