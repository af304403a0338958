//! Byte stuffing: inside the instruction and parameters, every `FF FF FD` is followed by an extra
//! `FD`, so that `FF FF FD` followed by anything else can only be a header and a receiver can resync.

/// Tracks how much of the pattern `FF FF FD` the last bytes have matched.
///
/// After a full match the state starts again from nothing, which is how the e-manual's reference
/// implementation behaves for overlapping runs such as `FF FF FF FD`.
#[derive(Clone, Copy, Default)]
struct Pattern(u8);

impl Pattern {
    /// Feeds one byte; true when it completes `FF FF FD`.
    fn feed(&mut self, byte: u8) -> bool {
        match (byte, self.0) {
            (0xFF, n) => {
                self.0 = (n + 1).min(2);
                false
            }
            (0xFD, 2) => {
                self.0 = 0;
                true
            }
            _ => {
                self.0 = 0;
                false
            }
        }
    }
}

/// Appends `payload` (instruction and parameters) to `out`, stuffed.
pub fn stuff_into(payload: &[u8], out: &mut Vec<u8>) {
    let mut pattern = Pattern::default();
    for &byte in payload {
        out.push(byte);
        if pattern.feed(byte) {
            out.push(0xFD);
        }
    }
}

/// `payload` stuffed.
pub fn stuff(payload: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(payload.len() + payload.len() / 3);
    stuff_into(payload, &mut out);
    out
}

/// Removes the stuffing of a received payload; `None` when an `FF FF FD` is not followed by `FD`
/// (the sender did not stuff, or a header sits where the payload should be).
pub fn unstuff(stuffed: &[u8]) -> Option<Vec<u8>> {
    let mut out = Vec::with_capacity(stuffed.len());
    let mut pattern = Pattern::default();
    let mut bytes = stuffed.iter().copied();
    while let Some(byte) = bytes.next() {
        out.push(byte);
        if pattern.feed(byte) && bytes.next() != Some(0xFD) {
            return None;
        }
    }
    Some(out)
}
