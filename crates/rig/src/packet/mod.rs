//! Dynamixel Protocol 2.0 framing: packets, byte stuffing, CRC-16 and a resynchronising decoder.
//!
//! A packet on the wire is `FF FF FD 00 | ID | LEN_L LEN_H | INST | params | CRC_L CRC_H`, where LEN
//! counts the (stuffed) instruction, parameters and CRC. [`Packet`] is the unstuffed view,
//! [`Request`] and [`Status`] give the instruction parameters their meaning, and [`Decoder`] turns
//! an arbitrary byte stream (split anywhere, with noise) back into packets.

mod crc;
mod decoder;
mod instruction;
mod stuffing;

pub use crc::{crc16, crc16_update};
pub use decoder::{DEFAULT_MAX_LENGTH, Decoder, decode};
pub use instruction::{BulkReadEntry, BulkWriteEntry, FactoryResetMode, PingInfo, Request, Status};
pub use stuffing::{stuff, unstuff};

use crate::error::PacketError;

/// The four bytes every packet starts with (`FF FF FD` and the reserved `00`).
pub const HEADER: [u8; 4] = [0xFF, 0xFF, 0xFD, 0x00];

/// The ID every servo listens to; servos answer a broadcast only for ping, sync read and bulk read.
pub const BROADCAST_ID: u8 = 0xFE;

/// Largest ID a single servo may have.
pub const MAX_SERVO_ID: u8 = 252;

/// Bytes of a packet around its stuffed payload: header, ID, length and CRC.
pub const OVERHEAD: usize = 4 + 1 + 2 + 2;

/// True for IDs a packet may carry: a servo ID or broadcast.
pub fn is_valid_id(id: u8) -> bool {
    id <= MAX_SERVO_ID || id == BROADCAST_ID
}

/// Instruction byte of a packet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Instruction {
    /// 0x01: is a servo with this ID there, and which model is it.
    Ping,
    /// 0x02: read bytes of the control table.
    Read,
    /// 0x03: write bytes of the control table.
    Write,
    /// 0x04: write, but apply only on Action.
    RegWrite,
    /// 0x05: apply the registered write.
    Action,
    /// 0x06: restore factory settings.
    FactoryReset,
    /// 0x08: restart the servo.
    Reboot,
    /// 0x10: reset the multi-turn position or clear errors.
    Clear,
    /// 0x55: the answer of a servo.
    Status,
    /// 0x82: the same item from several servos, each answering in turn.
    SyncRead,
    /// 0x83: the same item to several servos, no answer.
    SyncWrite,
    /// 0x92: different items from several servos.
    BulkRead,
    /// 0x93: different items to several servos, no answer.
    BulkWrite,
}

impl Instruction {
    /// The instruction byte.
    pub fn code(self) -> u8 {
        match self {
            Instruction::Ping => 0x01,
            Instruction::Read => 0x02,
            Instruction::Write => 0x03,
            Instruction::RegWrite => 0x04,
            Instruction::Action => 0x05,
            Instruction::FactoryReset => 0x06,
            Instruction::Reboot => 0x08,
            Instruction::Clear => 0x10,
            Instruction::Status => 0x55,
            Instruction::SyncRead => 0x82,
            Instruction::SyncWrite => 0x83,
            Instruction::BulkRead => 0x92,
            Instruction::BulkWrite => 0x93,
        }
    }

    /// The instruction of a byte, if Protocol 2.0 defines one.
    pub fn from_code(code: u8) -> Option<Self> {
        Some(match code {
            0x01 => Instruction::Ping,
            0x02 => Instruction::Read,
            0x03 => Instruction::Write,
            0x04 => Instruction::RegWrite,
            0x05 => Instruction::Action,
            0x06 => Instruction::FactoryReset,
            0x08 => Instruction::Reboot,
            0x10 => Instruction::Clear,
            0x55 => Instruction::Status,
            0x82 => Instruction::SyncRead,
            0x83 => Instruction::SyncWrite,
            0x92 => Instruction::BulkRead,
            0x93 => Instruction::BulkWrite,
            _ => return None,
        })
    }
}

/// One packet, unstuffed: who it is for (or from), the instruction and its parameters.
///
/// For a status packet the first parameter is the error byte; [`Status`] splits it off.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Packet {
    /// Servo ID (0–252) or [`BROADCAST_ID`].
    pub id: u8,
    /// What the packet asks for (or [`Instruction::Status`] for an answer).
    pub instruction: Instruction,
    /// Parameters, unstuffed.
    pub params: Vec<u8>,
}

impl Packet {
    /// A packet from its parts.
    pub fn new(id: u8, instruction: Instruction, params: Vec<u8>) -> Self {
        Packet {
            id,
            instruction,
            params,
        }
    }

    /// Appends the wire bytes of the packet (stuffed, with length and CRC) to `out`.
    pub fn encode_into(&self, out: &mut Vec<u8>) -> Result<(), PacketError> {
        if !is_valid_id(self.id) {
            return Err(PacketError::Id(self.id));
        }
        let start = out.len();
        out.extend_from_slice(&HEADER);
        out.push(self.id);
        out.extend_from_slice(&[0, 0]);
        let payload_start = out.len();
        // The instruction byte takes part in stuffing like the parameters do.
        let mut payload = Vec::with_capacity(1 + self.params.len());
        payload.push(self.instruction.code());
        payload.extend_from_slice(&self.params);
        stuffing::stuff_into(&payload, out);
        let length = out.len() - payload_start + 2;
        let Ok(length16) = u16::try_from(length) else {
            out.truncate(start);
            return Err(PacketError::TooLong(self.params.len()));
        };
        out[start + 5..start + 7].copy_from_slice(&length16.to_le_bytes());
        let crc = crc16(&out[start..]);
        out.extend_from_slice(&crc.to_le_bytes());
        Ok(())
    }

    /// The wire bytes of the packet.
    pub fn encode(&self) -> Result<Vec<u8>, PacketError> {
        let mut out = Vec::with_capacity(OVERHEAD + 1 + self.params.len() + 4);
        self.encode_into(&mut out)?;
        Ok(out)
    }
}
