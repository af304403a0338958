//! marblemaze

pub mod primitive;
