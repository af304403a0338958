//! marblemaze

pub mod control;
pub mod env;
pub mod primitive;
pub mod record;
pub mod segment;
pub mod teacher;
pub mod agent;
pub mod experiment;
pub mod plot;
pub mod hil;
