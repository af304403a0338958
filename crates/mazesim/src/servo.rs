//! servo (being written)
