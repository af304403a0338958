//! marblemaze

pub mod env;
pub mod primitive;
pub mod teacher;
