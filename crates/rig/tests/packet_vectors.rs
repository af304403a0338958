//! The ROBOTIS e-manual's Protocol 2.0 examples, byte for byte, in both directions.

use rig::packet::{
    Decoder, Instruction, Packet, PingInfo, Request, Status, crc16, decode, stuff, unstuff,
};
use rig::{PacketError, StatusError, StatusErrorKind};

fn hex(s: &str) -> Vec<u8> {
    s.split_whitespace()
        .map(|b| u8::from_str_radix(b, 16).unwrap())
        .collect()
}

const PING: &str = "FF FF FD 00 01 03 00 01 19 4E";
const PING_STATUS: &str = "FF FF FD 00 01 07 00 55 00 06 04 26 65 5D";
const READ: &str = "FF FF FD 00 01 07 00 02 84 00 04 00 1D 15";
const READ_STATUS: &str = "FF FF FD 00 01 08 00 55 00 A6 00 00 00 8C C0";
const WRITE: &str = "FF FF FD 00 01 09 00 03 74 00 00 02 00 00 CA 89";
const WRITE_STATUS: &str = "FF FF FD 00 01 04 00 55 00 A1 0C";

#[test]
fn crc16_has_the_umts_check_value() {
    assert_eq!(crc16(b"123456789"), 0xFEE8);
    assert_eq!(crc16(&[]), 0);
}

#[test]
fn crc16_matches_every_vector() {
    for v in [PING, PING_STATUS, READ, READ_STATUS, WRITE, WRITE_STATUS] {
        let bytes = hex(v);
        let n = bytes.len();
        let crc = u16::from_le_bytes([bytes[n - 2], bytes[n - 1]]);
        assert_eq!(crc16(&bytes[..n - 2]), crc, "{v}");
    }
}

#[test]
fn ping_encodes_and_its_status_decodes() {
    let packet = Request::Ping.to_packet(1).unwrap();
    assert_eq!(packet.encode().unwrap(), hex(PING));
    let (back, used) = decode(&hex(PING)).unwrap();
    assert_eq!(used, 10);
    assert_eq!(back, packet);
    assert_eq!(Request::from_packet(&back).unwrap(), Request::Ping);

    let (status, _) = decode(&hex(PING_STATUS)).unwrap();
    let status = Status::from_packet(&status).unwrap();
    assert_eq!(status.id, 1);
    assert!(status.error.is_ok());
    assert_eq!(
        status.ping_info().unwrap(),
        PingInfo {
            model: 1030,
            firmware: 38
        }
    );
    let answer = Status {
        id: 1,
        error: StatusError::from_byte(0),
        params: vec![0x06, 0x04, 0x26],
    };
    assert_eq!(answer.to_packet().encode().unwrap(), hex(PING_STATUS));
}

#[test]
fn read_encodes_and_its_status_decodes() {
    let request = Request::Read {
        address: 132,
        length: 4,
    };
    assert_eq!(request.to_packet(1).unwrap().encode().unwrap(), hex(READ));
    let (back, _) = decode(&hex(READ)).unwrap();
    assert_eq!(Request::from_packet(&back).unwrap(), request);

    let (status, used) = decode(&hex(READ_STATUS)).unwrap();
    assert_eq!(used, 15);
    let status = Status::from_packet(&status).unwrap();
    assert_eq!(status.params, 166u32.to_le_bytes());
    assert_eq!(status.to_packet().encode().unwrap(), hex(READ_STATUS));
}

#[test]
fn write_encodes_and_its_status_decodes() {
    let request = Request::Write {
        address: 116,
        data: 512u32.to_le_bytes().to_vec(),
    };
    assert_eq!(request.to_packet(1).unwrap().encode().unwrap(), hex(WRITE));
    let (back, _) = decode(&hex(WRITE)).unwrap();
    assert_eq!(Request::from_packet(&back).unwrap(), request);

    let (status, _) = decode(&hex(WRITE_STATUS)).unwrap();
    assert_eq!(
        status,
        Packet::new(1, Instruction::Status, vec![0x00]),
        "a write status carries only the error byte"
    );
}

#[test]
fn the_decoder_finds_all_six_vectors_in_one_stream() {
    let vectors = [PING, PING_STATUS, READ, READ_STATUS, WRITE, WRITE_STATUS];
    let mut stream = vec![0x00, 0xFF, 0x13];
    for v in vectors {
        stream.extend(hex(v));
    }
    let mut decoder = Decoder::new();
    decoder.push(&stream);
    let packets: Vec<Packet> = decoder.by_ref().map(Result::unwrap).collect();
    let expected: Vec<Packet> = vectors.iter().map(|v| decode(&hex(v)).unwrap().0).collect();
    assert_eq!(packets, expected);
    assert_eq!(decoder.discarded(), 3);
}

#[test]
fn stuffing_inserts_fd_after_each_ff_ff_fd() {
    assert_eq!(stuff(&[0xFF, 0xFF, 0xFD]), [0xFF, 0xFF, 0xFD, 0xFD]);
    assert_eq!(
        stuff(&[0x03, 0xFF, 0xFF, 0xFF, 0xFD, 0x00, 0xFF, 0xFF, 0xFD, 0xFD]),
        [
            0x03, 0xFF, 0xFF, 0xFF, 0xFD, 0xFD, 0x00, 0xFF, 0xFF, 0xFD, 0xFD, 0xFD
        ]
    );
    assert_eq!(stuff(&[0xFF, 0xFD, 0xFF, 0xFD]), [0xFF, 0xFD, 0xFF, 0xFD]);
    assert_eq!(unstuff(&[0xFF, 0xFF, 0xFD, 0x00]), None);
    assert_eq!(
        unstuff(&[0xFF, 0xFF, 0xFD, 0xFD, 0xFD]).unwrap(),
        [0xFF, 0xFF, 0xFD, 0xFD]
    );
}

#[test]
fn a_stuffed_write_counts_the_extra_byte_in_len_and_crc() {
    // Writing FF FF FD 00 at address 116 needs one stuffing byte.
    let packet = Request::Write {
        address: 116,
        data: vec![0xFF, 0xFF, 0xFD, 0x00],
    }
    .to_packet(1)
    .unwrap();
    let bytes = packet.encode().unwrap();
    assert_eq!(
        &bytes[..14],
        &hex("FF FF FD 00 01 0A 00 03 74 00 FF FF FD FD")[..]
    );
    assert_eq!(bytes.len(), 7 + 0x0A);
    assert_eq!(decode(&bytes).unwrap().0, packet);
}

#[test]
fn status_error_bits_are_typed() {
    let e = StatusError::from_byte(0x84);
    assert!(e.alert);
    assert_eq!(e.kind, Some(StatusErrorKind::DataRange));
    assert_eq!(e.to_byte(), 0x84);
    for (code, kind) in [
        (1, StatusErrorKind::ResultFail),
        (2, StatusErrorKind::Instruction),
        (3, StatusErrorKind::Crc),
        (4, StatusErrorKind::DataRange),
        (5, StatusErrorKind::DataLength),
        (6, StatusErrorKind::DataLimit),
        (7, StatusErrorKind::Access),
    ] {
        assert_eq!(StatusErrorKind::from_code(code), Some(kind));
        assert_eq!(kind.code(), code);
    }
    assert_eq!(StatusErrorKind::from_code(0), None);
    assert!(StatusError::from_byte(0).is_ok());
    assert_eq!(
        rig::HardwareError(0x24).to_string(),
        "overheating, overload"
    );
}

#[test]
fn decode_reports_what_is_wrong() {
    let mut bad = hex(PING);
    bad[8] ^= 0x01;
    assert!(matches!(decode(&bad), Err(PacketError::Crc { .. })));
    assert!(matches!(
        decode(&hex(PING)[..6]),
        Err(PacketError::Incomplete { .. })
    ));
    assert_eq!(decode(&[0x01, 0x02, 0x03]), Err(PacketError::NoHeader));
    let mut bad_id = hex(PING);
    bad_id[4] = 0xFD;
    assert_eq!(decode(&bad_id), Err(PacketError::Id(0xFD)));
}

#[test]
fn sync_and_bulk_requests_round_trip() {
    let requests = [
        Request::SyncRead {
            address: 132,
            length: 4,
            ids: vec![1, 2],
        },
        Request::SyncWrite {
            address: 116,
            length: 4,
            entries: vec![(1, vec![0, 2, 0, 0]), (2, vec![0xFF, 0xFF, 0xFD, 0x00])],
        },
        Request::Reboot,
        Request::Action,
        Request::FactoryReset(rig::packet::FactoryResetMode::ExceptIdAndBaud),
        Request::ClearMultiTurn,
        Request::BulkRead(vec![rig::packet::BulkReadEntry {
            id: 3,
            address: 70,
            length: 1,
        }]),
    ];
    for request in requests {
        let packet = request.to_packet(1).unwrap();
        let (back, _) = decode(&packet.encode().unwrap()).unwrap();
        assert_eq!(Request::from_packet(&back).unwrap(), request);
    }
    let ragged = Request::SyncWrite {
        address: 116,
        length: 4,
        entries: vec![(1, vec![0, 2])],
    };
    assert!(matches!(
        ragged.to_packet(1),
        Err(PacketError::Params { .. })
    ));
}
