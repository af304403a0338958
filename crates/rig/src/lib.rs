//! rig: the devices and links of a hardware marble maze.
//!
//! Two Dynamixel servos tilt the board and a camera watches it. Everything here also runs against
//! simulated devices through the same code path the hardware uses:
//!
//! - `packet`: Dynamixel Protocol 2.0 framing (byte stuffing, CRC-16) and a resynchronising
//!   stream decoder.
//! - `bus`: a client over a serial port (timeouts, retries, sync read/write).
//! - `board`: the two tilt axes in radians, with calibration and clamping.
//! - `device`: a simulated servo that answers on the far end of a pseudo-terminal.
//!
//! The crate knows devices and links, not policies or mazes.

#![deny(missing_docs)]

pub mod error;
pub mod camera;
pub mod homography;
pub mod kalman;
pub mod render;
pub mod tracker;

pub use error::{Error, HardwareError, PacketError, Result, StatusError, StatusErrorKind};
