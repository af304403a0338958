//! CRC-16 of Protocol 2.0: polynomial 0x8005, initial value 0, not reflected, no final XOR
//! (the CRC-16/UMTS parameters, check value 0xFEE8).

/// Byte-at-a-time table, built at compile time so the decoder never pays for it.
const TABLE: [u16; 256] = {
    let mut table = [0u16; 256];
    let mut i = 0;
    while i < 256 {
        let mut crc = (i as u16) << 8;
        let mut bit = 0;
        while bit < 8 {
            crc = if crc & 0x8000 != 0 {
                (crc << 1) ^ 0x8005
            } else {
                crc << 1
            };
            bit += 1;
        }
        table[i] = crc;
        i += 1;
    }
    table
};

/// CRC-16 of `data`, continuing from `crc` (start from 0).
pub fn crc16_update(crc: u16, data: &[u8]) -> u16 {
    data.iter().fold(crc, |crc, &byte| {
        (crc << 8) ^ TABLE[usize::from(((crc >> 8) as u8) ^ byte)]
    })
}

/// CRC-16 of a whole byte string, as carried little-endian at the end of every packet.
pub fn crc16(data: &[u8]) -> u16 {
    crc16_update(0, data)
}
