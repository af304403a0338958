//! The meaning of instruction and status parameters: [`Request`] for what the host asks,
//! [`Status`] for what a servo answers.

use super::{BROADCAST_ID, Instruction, Packet};
use crate::error::{PacketError, StatusError};

/// What Factory Reset keeps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FactoryResetMode {
    /// 0xFF: reset everything, ID and baud rate too.
    All,
    /// 0x01: reset everything but the ID.
    ExceptId,
    /// 0x02: reset everything but the ID and the baud rate.
    ExceptIdAndBaud,
}

impl FactoryResetMode {
    fn code(self) -> u8 {
        match self {
            FactoryResetMode::All => 0xFF,
            FactoryResetMode::ExceptId => 0x01,
            FactoryResetMode::ExceptIdAndBaud => 0x02,
        }
    }

    fn from_code(code: u8) -> Option<Self> {
        match code {
            0xFF => Some(FactoryResetMode::All),
            0x01 => Some(FactoryResetMode::ExceptId),
            0x02 => Some(FactoryResetMode::ExceptIdAndBaud),
            _ => None,
        }
    }
}

/// One servo's part of a bulk read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BulkReadEntry {
    /// Servo ID.
    pub id: u8,
    /// First control table address.
    pub address: u16,
    /// Bytes to read.
    pub length: u16,
}

/// One servo's part of a bulk write.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BulkWriteEntry {
    /// Servo ID.
    pub id: u8,
    /// First control table address.
    pub address: u16,
    /// Bytes to write.
    pub data: Vec<u8>,
}

/// An instruction with its parameters decoded.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum Request {
    /// Ping.
    Ping,
    /// Read `length` bytes from `address`.
    Read {
        /// First control table address.
        address: u16,
        /// Bytes to read.
        length: u16,
    },
    /// Write `data` at `address`.
    Write {
        /// First control table address.
        address: u16,
        /// Bytes to write.
        data: Vec<u8>,
    },
    /// Register a write, applied on [`Request::Action`].
    RegWrite {
        /// First control table address.
        address: u16,
        /// Bytes to write.
        data: Vec<u8>,
    },
    /// Apply the registered write.
    Action,
    /// Restore factory settings.
    FactoryReset(FactoryResetMode),
    /// Restart.
    Reboot,
    /// Reset the multi-turn present position to within one turn.
    ClearMultiTurn,
    /// Read the same item from several servos; each answers in the order of `ids`.
    SyncRead {
        /// First control table address.
        address: u16,
        /// Bytes to read from each.
        length: u16,
        /// Servos to read, in answering order.
        ids: Vec<u8>,
    },
    /// Write the same item of several servos (same length for all).
    SyncWrite {
        /// First control table address.
        address: u16,
        /// Bytes written to each servo.
        length: u16,
        /// Servo IDs and their data.
        entries: Vec<(u8, Vec<u8>)>,
    },
    /// Read different items from several servos.
    BulkRead(Vec<BulkReadEntry>),
    /// Write different items of several servos.
    BulkWrite(Vec<BulkWriteEntry>),
}

/// Parameters of Clear for "reset the multi-turn position": 0x01 and the key `44 58 4C 22`.
const CLEAR_MULTI_TURN: [u8; 5] = [0x01, 0x44, 0x58, 0x4C, 0x22];

fn le16(bytes: &[u8], at: usize) -> u16 {
    u16::from_le_bytes([bytes[at], bytes[at + 1]])
}

impl Request {
    /// The instruction this request is sent as.
    pub fn instruction(&self) -> Instruction {
        match self {
            Request::Ping => Instruction::Ping,
            Request::Read { .. } => Instruction::Read,
            Request::Write { .. } => Instruction::Write,
            Request::RegWrite { .. } => Instruction::RegWrite,
            Request::Action => Instruction::Action,
            Request::FactoryReset(_) => Instruction::FactoryReset,
            Request::Reboot => Instruction::Reboot,
            Request::ClearMultiTurn => Instruction::Clear,
            Request::SyncRead { .. } => Instruction::SyncRead,
            Request::SyncWrite { .. } => Instruction::SyncWrite,
            Request::BulkRead(_) => Instruction::BulkRead,
            Request::BulkWrite(_) => Instruction::BulkWrite,
        }
    }

    /// The packet sending this request to `id`; sync and bulk requests always go to broadcast.
    pub fn to_packet(&self, id: u8) -> Result<Packet, PacketError> {
        let instruction = self.instruction();
        let malformed = |why| PacketError::Params { instruction, why };
        let mut params = Vec::new();
        let id = match self {
            Request::Ping | Request::Action | Request::Reboot => id,
            Request::Read { address, length } => {
                params.extend_from_slice(&address.to_le_bytes());
                params.extend_from_slice(&length.to_le_bytes());
                id
            }
            Request::Write { address, data } | Request::RegWrite { address, data } => {
                params.extend_from_slice(&address.to_le_bytes());
                params.extend_from_slice(data);
                id
            }
            Request::FactoryReset(mode) => {
                params.push(mode.code());
                id
            }
            Request::ClearMultiTurn => {
                params.extend_from_slice(&CLEAR_MULTI_TURN);
                id
            }
            Request::SyncRead {
                address,
                length,
                ids,
            } => {
                params.extend_from_slice(&address.to_le_bytes());
                params.extend_from_slice(&length.to_le_bytes());
                params.extend_from_slice(ids);
                BROADCAST_ID
            }
            Request::SyncWrite {
                address,
                length,
                entries,
            } => {
                params.extend_from_slice(&address.to_le_bytes());
                params.extend_from_slice(&length.to_le_bytes());
                for (servo, data) in entries {
                    if data.len() != usize::from(*length) {
                        return Err(malformed("every servo's data must have the sync length"));
                    }
                    params.push(*servo);
                    params.extend_from_slice(data);
                }
                BROADCAST_ID
            }
            Request::BulkRead(entries) => {
                for entry in entries {
                    params.push(entry.id);
                    params.extend_from_slice(&entry.address.to_le_bytes());
                    params.extend_from_slice(&entry.length.to_le_bytes());
                }
                BROADCAST_ID
            }
            Request::BulkWrite(entries) => {
                for entry in entries {
                    let length = u16::try_from(entry.data.len())
                        .map_err(|_| PacketError::TooLong(entry.data.len()))?;
                    params.push(entry.id);
                    params.extend_from_slice(&entry.address.to_le_bytes());
                    params.extend_from_slice(&length.to_le_bytes());
                    params.extend_from_slice(&entry.data);
                }
                BROADCAST_ID
            }
        };
        Ok(Packet::new(id, instruction, params))
    }

    /// The request a packet carries (the servo side of the protocol).
    pub fn from_packet(packet: &Packet) -> Result<Request, PacketError> {
        let instruction = packet.instruction;
        let malformed = |why| PacketError::Params { instruction, why };
        let p = &packet.params;
        Ok(match instruction {
            Instruction::Ping => Request::Ping,
            Instruction::Action => Request::Action,
            Instruction::Reboot => Request::Reboot,
            Instruction::Read => {
                if p.len() != 4 {
                    return Err(malformed("needs address and length (4 bytes)"));
                }
                Request::Read {
                    address: le16(p, 0),
                    length: le16(p, 2),
                }
            }
            Instruction::Write | Instruction::RegWrite => {
                if p.len() < 3 {
                    return Err(malformed("needs an address and at least one byte"));
                }
                let address = le16(p, 0);
                let data = p[2..].to_vec();
                if instruction == Instruction::Write {
                    Request::Write { address, data }
                } else {
                    Request::RegWrite { address, data }
                }
            }
            Instruction::FactoryReset => match p.as_slice() {
                [code] => Request::FactoryReset(
                    FactoryResetMode::from_code(*code).ok_or(malformed("unknown reset mode"))?,
                ),
                _ => return Err(malformed("needs one mode byte")),
            },
            Instruction::Clear => {
                if p.as_slice() != CLEAR_MULTI_TURN {
                    return Err(malformed("only the multi-turn clear is known"));
                }
                Request::ClearMultiTurn
            }
            Instruction::SyncRead => {
                if p.len() < 5 {
                    return Err(malformed("needs address, length and at least one ID"));
                }
                Request::SyncRead {
                    address: le16(p, 0),
                    length: le16(p, 2),
                    ids: p[4..].to_vec(),
                }
            }
            Instruction::SyncWrite => {
                if p.len() < 4 {
                    return Err(malformed("needs address and length"));
                }
                let length = le16(p, 2);
                let stride = 1 + usize::from(length);
                let body = &p[4..];
                if length == 0 || body.is_empty() || !body.len().is_multiple_of(stride) {
                    return Err(malformed(
                        "data does not split into (ID, length bytes) entries",
                    ));
                }
                Request::SyncWrite {
                    address: le16(p, 0),
                    length,
                    entries: body
                        .chunks(stride)
                        .map(|chunk| (chunk[0], chunk[1..].to_vec()))
                        .collect(),
                }
            }
            Instruction::BulkRead => {
                if p.is_empty() || !p.len().is_multiple_of(5) {
                    return Err(malformed("entries are ID, address, length (5 bytes)"));
                }
                Request::BulkRead(
                    p.chunks(5)
                        .map(|c| BulkReadEntry {
                            id: c[0],
                            address: le16(c, 1),
                            length: le16(c, 3),
                        })
                        .collect(),
                )
            }
            Instruction::BulkWrite => {
                let mut entries = Vec::new();
                let mut rest = p.as_slice();
                while !rest.is_empty() {
                    if rest.len() < 5 {
                        return Err(malformed("entry shorter than ID, address, length"));
                    }
                    let length = usize::from(le16(rest, 3));
                    if rest.len() < 5 + length {
                        return Err(malformed("entry data shorter than its length"));
                    }
                    entries.push(BulkWriteEntry {
                        id: rest[0],
                        address: le16(rest, 1),
                        data: rest[5..5 + length].to_vec(),
                    });
                    rest = &rest[5 + length..];
                }
                if entries.is_empty() {
                    return Err(malformed("no entries"));
                }
                Request::BulkWrite(entries)
            }
            Instruction::Status => return Err(malformed("a status packet is not a request")),
        })
    }
}

/// What a ping answers: the model number and firmware version.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct PingInfo {
    /// Model number (1200 for the XL330-M288, 1020 for the XM430-W350).
    pub model: u16,
    /// Firmware version.
    pub firmware: u8,
}

/// A status packet: the servo's answer, its error byte and the parameters after it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Status {
    /// ID of the servo that answered.
    pub id: u8,
    /// The error byte.
    pub error: StatusError,
    /// Parameters after the error byte (read data, ping information).
    pub params: Vec<u8>,
}

impl Status {
    /// The status packet carrying this answer.
    pub fn to_packet(&self) -> Packet {
        let mut params = Vec::with_capacity(1 + self.params.len());
        params.push(self.error.to_byte());
        params.extend_from_slice(&self.params);
        Packet::new(self.id, Instruction::Status, params)
    }

    /// The answer a status packet carries.
    pub fn from_packet(packet: &Packet) -> Result<Status, PacketError> {
        let instruction = packet.instruction;
        if instruction != Instruction::Status {
            return Err(PacketError::Params {
                instruction,
                why: "not a status packet",
            });
        }
        let Some((&error, params)) = packet.params.split_first() else {
            return Err(PacketError::Params {
                instruction,
                why: "status packet without its error byte",
            });
        };
        Ok(Status {
            id: packet.id,
            error: StatusError::from_byte(error),
            params: params.to_vec(),
        })
    }

    /// The model number and firmware of a ping answer.
    pub fn ping_info(&self) -> Result<PingInfo, PacketError> {
        match self.params.as_slice() {
            [lo, hi, firmware] => Ok(PingInfo {
                model: u16::from_le_bytes([*lo, *hi]),
                firmware: *firmware,
            }),
            other => Err(PacketError::Short {
                got: other.len(),
                wanted: 3,
            }),
        }
    }
}
