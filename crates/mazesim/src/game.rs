//! game (being written)
