//! The XL330 / XM430 control table: addresses, sizes and who may write them.

/// Model Number (2 bytes, read only).
pub const MODEL_NUMBER: u16 = 0;
/// Firmware Version (1 byte, read only).
pub const FIRMWARE_VERSION: u16 = 6;
/// ID (EEPROM).
pub const ID: u16 = 7;
/// Baud Rate (EEPROM; 1 = 57 600, 3 = 1 000 000).
pub const BAUD_RATE: u16 = 8;
/// Return Delay Time (EEPROM; units of 2 µs).
pub const RETURN_DELAY: u16 = 9;
/// Operating Mode (EEPROM; 3 = position control).
pub const OPERATING_MODE: u16 = 11;
/// Max Position Limit (EEPROM, 4 bytes).
pub const MAX_POSITION_LIMIT: u16 = 48;
/// Min Position Limit (EEPROM, 4 bytes).
pub const MIN_POSITION_LIMIT: u16 = 52;
/// Torque Enable (1 byte).
pub const TORQUE_ENABLE: u16 = 64;
/// Status Return Level (0: ping only, 1: ping and read, 2: all).
pub const STATUS_RETURN_LEVEL: u16 = 68;
/// Registered Instruction (read only).
pub const REGISTERED_INSTRUCTION: u16 = 69;
/// Hardware Error Status (read only).
pub const HARDWARE_ERROR_STATUS: u16 = 70;
/// Bus Watchdog (units of 20 ms; 0 off; reads 0xFF once it has fired).
pub const BUS_WATCHDOG: u16 = 98;
/// Goal Current (2 bytes).
pub const GOAL_CURRENT: u16 = 102;
/// Goal Velocity (4 bytes).
pub const GOAL_VELOCITY: u16 = 104;
/// Goal Position (4 bytes).
pub const GOAL_POSITION: u16 = 116;
/// Moving (1 byte, read only).
pub const MOVING: u16 = 122;
/// Present Velocity (4 bytes, read only; units of 0.229 rev/min).
pub const PRESENT_VELOCITY: u16 = 128;
/// Present Position (4 bytes, read only).
pub const PRESENT_POSITION: u16 = 132;
/// Present Input Voltage (2 bytes, read only; units of 0.1 V).
pub const PRESENT_INPUT_VOLTAGE: u16 = 144;
/// Present Temperature (1 byte, read only; °C).
pub const PRESENT_TEMPERATURE: u16 = 146;
/// Bytes of the table the simulated servo models.
pub const SIZE: usize = 147;

/// Who may write an item.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Access {
    /// Never written by the host.
    ReadOnly,
    /// Written only while torque is off.
    Eeprom,
    /// Written any time.
    ReadWrite,
}

/// One item: address, size in bytes, access.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Item {
    /// First address.
    pub address: u16,
    /// Size in bytes.
    pub size: u16,
    /// Who may write it.
    pub access: Access,
}

const fn item(address: u16, size: u16, access: Access) -> Item {
    Item {
        address,
        size,
        access,
    }
}

use Access::{Eeprom as E, ReadOnly as R, ReadWrite as W};

/// Every item of the XL330-M288 table up to Present Temperature.
pub const ITEMS: &[Item] = &[
    item(0, 2, R),
    item(2, 4, R),
    item(6, 1, R),
    item(7, 1, E),
    item(8, 1, E),
    item(9, 1, E),
    item(10, 1, E),
    item(11, 1, E),
    item(12, 1, E),
    item(13, 1, E),
    item(20, 4, E),
    item(24, 4, E),
    item(31, 1, E),
    item(32, 2, E),
    item(34, 2, E),
    item(36, 2, E),
    item(38, 2, E),
    item(44, 4, E),
    item(48, 4, E),
    item(52, 4, E),
    item(60, 1, E),
    item(63, 1, E),
    item(64, 1, W),
    item(65, 1, W),
    item(68, 1, W),
    item(69, 1, R),
    item(70, 1, R),
    item(76, 2, W),
    item(78, 2, W),
    item(80, 2, W),
    item(82, 2, W),
    item(84, 2, W),
    item(88, 2, W),
    item(90, 2, W),
    item(98, 1, W),
    item(100, 2, W),
    item(102, 2, W),
    item(104, 4, W),
    item(108, 4, W),
    item(112, 4, W),
    item(116, 4, W),
    item(120, 2, R),
    item(122, 1, R),
    item(123, 1, R),
    item(124, 2, R),
    item(126, 2, R),
    item(128, 4, R),
    item(132, 4, R),
    item(136, 4, R),
    item(140, 4, R),
    item(144, 2, R),
    item(146, 1, R),
];

/// The item holding `address`.
pub fn item_at(address: u16) -> Option<Item> {
    ITEMS
        .iter()
        .copied()
        .find(|i| (i.address..i.address + i.size).contains(&address))
}
