//! marblemaze

pub mod control;
pub mod env;
pub mod primitive;
pub mod record;
pub mod segment;
pub mod teacher;
