//! rig: the devices and links of a hardware marble maze.
//!
//! Two Dynamixel servos tilt the board and a camera watches it. Everything here also runs against
//! simulated devices through the same code path the hardware uses:
//!
//! - [`packet`]: Dynamixel Protocol 2.0 framing (byte stuffing, CRC-16) and a resynchronising
//!   stream decoder.
//! - [`bus`]: a client over a serial port (timeouts, retries, sync read/write).
//! - [`board`]: the two tilt axes in radians, with calibration and clamping.
//! - [`device`]: a simulated servo that answers on the far end of a pseudo-terminal.
//! - [`camera`]: frame sources (raw frames from a file, pipe or socket; the simulated camera; V4L2
//!   capture with the `v4l2` feature) behind one [`camera::FrameSource`] trait.
//! - [`render`]: the simulated camera's view of a [`render::Scene`] (perspective, blur, lighting).
//! - [`tracker`]: the marble's board position and velocity from frames ([`homography`] for the
//!   board calibration, [`kalman`] for the filter).
//!
//! The crate knows devices and links, not policies or mazes.
//!
//! The servo side in a few lines, against the simulated servos over a pseudo-terminal (on hardware,
//! `Bus::open("/dev/ttyUSB0", BusConfig::default())` replaces `simulated_bus`):
//!
//! ```
//! use rig::{Board, BusConfig, Calibration, DeviceConfig, FirstOrderServos, simulated_bus};
//!
//! let (bus, servos) = simulated_bus(
//!     FirstOrderServos::new(2, 2048),
//!     DeviceConfig::default(),
//!     BusConfig::default(),
//! )?;
//! let mut board = Board::connect(bus, Calibration::default())?;
//! board.set_torque(true)?;
//! // NaN is never sent: that axis is commanded level, and the report says so.
//! let report = board.command([0.05, f64::NAN])?;
//! assert!(report.was_clamped());
//! assert_eq!(report.ticks, [2048 + 33, 2048]);
//! drop(board); // torque off
//! assert_eq!(servos.table(1).map(|t| t[64]), Some(0));
//! # Ok::<(), rig::Error>(())
//! ```

#![deny(missing_docs)]

pub mod board;
pub mod bus;
pub mod camera;
pub mod device;
pub mod error;
pub mod homography;
pub mod kalman;
pub mod packet;
pub mod render;
pub mod tracker;

pub use board::{Board, Calibration, CommandReport};
pub use bus::{Bus, BusConfig, RetryPolicy};
pub use device::{DeviceConfig, DeviceHandle, Faults, FirstOrderServos, ServoPlant, simulated_bus};
pub use error::{Error, HardwareError, PacketError, Result, StatusError, StatusErrorKind};
