//! features (being written)
