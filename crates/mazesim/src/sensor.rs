//! sensor (being written)
