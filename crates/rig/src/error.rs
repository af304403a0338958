//! Errors of the rig crate: one enum, [`Error`], with the protocol's own failures nested as data.
//!
//! The servo bus keeps three failures apart because a control loop reacts differently to each:
//! no status packet at all ([`Error::NoStatus`], the servo is unpowered, unplugged or has another
//! ID), a status packet that arrived damaged ([`Error::Corrupt`], noise on the line: retry), and a
//! well-formed status that reports a problem ([`Error::Status`] / [`Error::Hardware`]: the servo
//! itself refuses or is in trouble).

use std::fmt;
use std::time::Duration;

/// Result of the rig crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Everything that can go wrong in the rig crate.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A packet could not be built or parsed.
    #[error("packet: {0}")]
    Packet(#[from] PacketError),
    /// The servo did not answer within the timeout computed for this exchange.
    #[error(
        "servo {id}: no status packet within {timeout:?} (unpowered, unplugged, wrong ID or baud rate?)"
    )]
    NoStatus {
        /// ID the status packet was expected from.
        id: u8,
        /// How long the bus waited.
        timeout: Duration,
    },
    /// Bytes arrived but no valid status packet could be assembled from them.
    #[error("servo {id}: corrupt status packet ({source})")]
    Corrupt {
        /// ID the status packet was expected from.
        id: u8,
        /// The last decoding failure seen while waiting.
        source: PacketError,
    },
    /// A well-formed status packet came back, but from the wrong servo, with the wrong shape or
    /// with a value the servo cannot report (a present position outside 0–4095).
    #[error("servo {id}: unexpected status: {what}")]
    UnexpectedStatus {
        /// ID the status packet was expected from.
        id: u8,
        /// What was wrong with it.
        what: String,
    },
    /// The servo refused the instruction (error field of the status packet, low 7 bits).
    #[error("servo {id} refused the instruction: {error}")]
    Status {
        /// ID of the servo that answered.
        id: u8,
        /// The error it reported.
        error: StatusError,
    },
    /// The servo raised its Alert bit; its Hardware Error Status (address 70) says why.
    #[error("servo {id} hardware alert: {status}")]
    Hardware {
        /// ID of the servo that raised the alert.
        id: u8,
        /// The hardware error bits it reported.
        status: HardwareError,
    },
    /// The serial port could not be opened or configured.
    #[error("serial port {port}: {source}")]
    Port {
        /// Name of the port (device path or description).
        port: String,
        /// The underlying error.
        source: serialport::Error,
    },
    /// Reading from or writing to the link failed.
    #[error("link I/O failed while {during}: {source}")]
    Io {
        /// What the crate was doing.
        during: &'static str,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The other end of the link has gone away (port closed, cable pulled, device dropped).
    #[error("link closed while {during}")]
    Closed {
        /// What the crate was doing.
        during: &'static str,
    },
    /// A configuration value (calibration, baud rate, IDs, ...) does not make sense.
    #[error("invalid configuration: {0}")]
    Config(String),
    /// The board was commanded level but did not get there in time.
    #[error("the board did not come level within {timeout:?}: axes at {angles:?} rad")]
    NotLevel {
        /// The axes' angles read last, rad.
        angles: [f64; 2],
        /// How long the board was given.
        timeout: Duration,
    },
    /// A camera link, the simulated camera or the tracker failed.
    #[error("camera: {0}")]
    Camera(#[from] CameraError),
}

/// Why a byte string is not a valid Protocol 2.0 packet, or why a packet cannot be encoded.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum PacketError {
    /// The CRC in the packet does not match the CRC of its bytes.
    #[error("CRC mismatch: packet says {received:#06x}, bytes give {computed:#06x}")]
    Crc {
        /// CRC carried by the packet.
        received: u16,
        /// CRC computed over the received bytes.
        computed: u16,
    },
    /// The length field is too small to hold an instruction and a CRC, or too large to be real.
    #[error("length field {0} out of range")]
    Length(u16),
    /// The reserved byte after the header is not 0x00.
    #[error("reserved byte is {0:#04x}, not 0x00")]
    Reserved(u8),
    /// The ID is neither a servo ID (0–252) nor broadcast (254).
    #[error("ID {0} is not a servo ID (0-252) nor broadcast (254)")]
    Id(u8),
    /// The instruction byte is not one of Protocol 2.0.
    #[error("unknown instruction {0:#04x}")]
    Instruction(u8),
    /// Byte stuffing is inconsistent (an `FF FF FD` inside the payload not followed by `FD`).
    #[error("byte stuffing broken inside the payload")]
    Stuffing,
    /// A status packet carries too few parameters for what was asked.
    #[error("status packet too short: {got} parameter bytes, {wanted} expected")]
    Short {
        /// Parameter bytes received.
        got: usize,
        /// Parameter bytes needed.
        wanted: usize,
    },
    /// The packet to encode would not fit the 16-bit length field or the wire limits.
    #[error("payload of {0} bytes too long for one packet")]
    TooLong(usize),
    /// The bytes end before the packet does.
    #[error("packet incomplete: {got} bytes of {needed}")]
    Incomplete {
        /// Bytes the packet needs, as far as its header tells.
        needed: usize,
        /// Bytes available.
        got: usize,
    },
    /// The bytes do not start with the header `FF FF FD 00`.
    #[error("no packet header (FF FF FD 00) at the start")]
    NoHeader,
    /// A packet was cut short: a complete packet starts inside it.
    #[error("packet cut short by the next header")]
    Truncated,
    /// The parameters do not have the shape the instruction needs.
    #[error("{instruction:?} packet malformed: {why}")]
    Params {
        /// The instruction whose parameters are wrong.
        instruction: crate::packet::Instruction,
        /// What is wrong with them.
        why: &'static str,
    },
}

/// Error field of a status packet: the Alert bit and the instruction error in the low 7 bits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StatusError {
    /// Bit 7: the servo has a hardware problem (read Hardware Error Status, address 70).
    pub alert: bool,
    /// Low 7 bits: why the instruction failed, if it did.
    pub kind: Option<StatusErrorKind>,
}

impl StatusError {
    /// Splits the raw error byte of a status packet.
    pub fn from_byte(byte: u8) -> Self {
        StatusError {
            alert: byte & 0x80 != 0,
            kind: StatusErrorKind::from_code(byte & 0x7f),
        }
    }

    /// The raw error byte.
    pub fn to_byte(self) -> u8 {
        (if self.alert { 0x80 } else { 0 }) | self.kind.map_or(0, StatusErrorKind::code)
    }

    /// True when neither the alert bit nor an instruction error is set.
    pub fn is_ok(self) -> bool {
        !self.alert && self.kind.is_none()
    }
}

impl fmt::Display for StatusError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.kind, self.alert) {
            (Some(kind), true) => write!(f, "{kind} (and hardware alert)"),
            (Some(kind), false) => write!(f, "{kind}"),
            (None, true) => write!(f, "hardware alert"),
            (None, false) => write!(f, "no error"),
        }
    }
}

/// Instruction error codes of the status packet (low 7 bits of the error byte).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum StatusErrorKind {
    /// 1: the servo failed to process the instruction.
    ResultFail,
    /// 2: undefined instruction, or Action without a Reg Write.
    Instruction,
    /// 3: the CRC of the instruction packet did not match.
    Crc,
    /// 4: the value to write is outside the range of the item.
    DataRange,
    /// 5: the data is shorter than the item.
    DataLength,
    /// 6: the value exceeds the item's limit.
    DataLimit,
    /// 7: read-only item written, write-only item read, or EEPROM written with torque on.
    Access,
    /// Any other code (reserved by the protocol).
    Other(u8),
}

impl StatusErrorKind {
    /// Kind of a non-zero 7-bit code; `None` for 0 (no error).
    pub fn from_code(code: u8) -> Option<Self> {
        Some(match code & 0x7f {
            0 => return None,
            1 => StatusErrorKind::ResultFail,
            2 => StatusErrorKind::Instruction,
            3 => StatusErrorKind::Crc,
            4 => StatusErrorKind::DataRange,
            5 => StatusErrorKind::DataLength,
            6 => StatusErrorKind::DataLimit,
            7 => StatusErrorKind::Access,
            other => StatusErrorKind::Other(other),
        })
    }

    /// The 7-bit code.
    pub fn code(self) -> u8 {
        match self {
            StatusErrorKind::ResultFail => 1,
            StatusErrorKind::Instruction => 2,
            StatusErrorKind::Crc => 3,
            StatusErrorKind::DataRange => 4,
            StatusErrorKind::DataLength => 5,
            StatusErrorKind::DataLimit => 6,
            StatusErrorKind::Access => 7,
            StatusErrorKind::Other(code) => code & 0x7f,
        }
    }
}

impl fmt::Display for StatusErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            StatusErrorKind::ResultFail => write!(f, "result fail"),
            StatusErrorKind::Instruction => write!(f, "instruction error"),
            StatusErrorKind::Crc => write!(f, "CRC error in the instruction packet"),
            StatusErrorKind::DataRange => write!(f, "data range error"),
            StatusErrorKind::DataLength => write!(f, "data length error"),
            StatusErrorKind::DataLimit => write!(f, "data limit error"),
            StatusErrorKind::Access => write!(f, "access error"),
            StatusErrorKind::Other(code) => write!(f, "reserved error code {code}"),
        }
    }
}

/// Hardware Error Status (control table address 70) of an XL330 / XM430.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct HardwareError(pub u8);

impl HardwareError {
    /// Bit 0: input voltage outside the operating range.
    pub const INPUT_VOLTAGE: u8 = 1 << 0;
    /// Bit 2: internal temperature above the limit.
    pub const OVERHEATING: u8 = 1 << 2;
    /// Bit 3: the motor encoder malfunctions.
    pub const MOTOR_ENCODER: u8 = 1 << 3;
    /// Bit 4: electrical shock on the circuit, or insufficient power.
    pub const ELECTRICAL_SHOCK: u8 = 1 << 4;
    /// Bit 5: persistent load beyond the maximum output.
    pub const OVERLOAD: u8 = 1 << 5;

    const NAMES: [(u8, &'static str); 5] = [
        (Self::INPUT_VOLTAGE, "input voltage"),
        (Self::OVERHEATING, "overheating"),
        (Self::MOTOR_ENCODER, "motor encoder"),
        (Self::ELECTRICAL_SHOCK, "electrical shock"),
        (Self::OVERLOAD, "overload"),
    ];

    /// True when the given bit (one of the associated constants) is set.
    pub fn has(self, bit: u8) -> bool {
        self.0 & bit != 0
    }

    /// True when no bit is set.
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }
}

impl fmt::Display for HardwareError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.0 == 0 {
            return write!(f, "none");
        }
        let mut first = true;
        let mut known = 0u8;
        for (bit, name) in Self::NAMES {
            if self.has(bit) {
                if !first {
                    write!(f, ", ")?;
                }
                write!(f, "{name}")?;
                first = false;
                known |= bit;
            }
        }
        let rest = self.0 & !known;
        if rest != 0 {
            if !first {
                write!(f, ", ")?;
            }
            write!(f, "unknown bits {rest:#04x}")?;
        }
        Ok(())
    }
}

/// Failures of the camera links, the renderer and the tracker's calibration.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CameraError {
    /// The stream ended cleanly between two frames.
    #[error("end of frame stream after {frames} frames")]
    EndOfStream {
        /// Frames read before the end.
        frames: u64,
    },
    /// The stream ended inside a frame.
    #[error("frame {frame} (byte {offset}) truncated in its {part}: {got} of {wanted} bytes")]
    Truncated {
        /// Index of the frame in the stream (0 = first).
        frame: u64,
        /// Byte offset of the frame's header in the stream.
        offset: u64,
        /// `"header"` or `"pixels"`.
        part: &'static str,
        /// Bytes the part needs.
        wanted: usize,
        /// Bytes that arrived.
        got: usize,
    },
    /// A frame header is not a valid raw frame header.
    #[error("frame {frame} (byte {offset}): corrupt header: {what}")]
    CorruptHeader {
        /// Index of the frame in the stream (0 = first).
        frame: u64,
        /// Byte offset of the header in the stream.
        offset: u64,
        /// What is wrong with it.
        what: String,
    },
    /// A frame header names another image size than the stream's: the size it was opened with
    /// (`--width`/`--height`) or, without one, the size of its first frame. A live link does
    /// not change size mid-stream, so the header is damaged, and reading its pixels would
    /// swallow the wrong number of bytes.
    #[error(
        "frame {frame} (byte {offset}): header says {width}x{height} pixels, but the stream's frames are {expected_width}x{expected_height}"
    )]
    UnexpectedSize {
        /// Index of the frame in the stream (0 = first).
        frame: u64,
        /// Byte offset of the header in the stream.
        offset: u64,
        /// Width the header names, pixels.
        width: u32,
        /// Height the header names, pixels.
        height: u32,
        /// Width every frame of the stream must have, pixels.
        expected_width: u32,
        /// Height every frame of the stream must have, pixels.
        expected_height: u32,
    },
    /// A frame did not arrive whole within the frame deadline: the producer sends, but too
    /// slowly for the loop (each read alone may be within its own timeout).
    #[error(
        "frame {frame}: only {got} of {wanted} bytes arrived within the frame deadline of {deadline:?}: the camera is too slow or stalling"
    )]
    FrameDeadline {
        /// Index of the frame being read.
        frame: u64,
        /// The deadline for one whole frame, from the start of its read.
        deadline: Duration,
        /// Bytes of the frame (header and pixels) that arrived in time.
        got: usize,
        /// Bytes the frame needs, as far as known (the header's 32 until it has arrived).
        wanted: usize,
    },
    /// A frame source could not be opened.
    #[error("cannot open frame source {source_name}: {source}")]
    Open {
        /// Path or description of the source.
        source_name: String,
        /// The underlying error.
        source: std::io::Error,
    },
    /// Reading a frame failed.
    #[error("reading frame {frame} failed: {source}")]
    Read {
        /// Index of the frame being read.
        frame: u64,
        /// The underlying error.
        source: std::io::Error,
    },
    /// Writing a frame failed.
    #[error("writing a frame failed: {source}")]
    Write {
        /// The underlying error.
        source: std::io::Error,
    },
    /// A frame's contents do not match its description.
    #[error("bad frame: {0}")]
    BadFrame(String),
    /// A capture device refused or failed (V4L2).
    #[error("camera device {device}: {what}")]
    Device {
        /// Device path.
        device: String,
        /// What went wrong.
        what: String,
    },
    /// A scene or camera model to render is invalid.
    #[error("invalid scene: {0}")]
    Scene(String),
    /// A homography could not be computed from the given points.
    #[error("homography: {0}")]
    Homography(String),
}
