//! distance (being written)
