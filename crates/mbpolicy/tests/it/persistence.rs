//! Save and load: round trips, atomic replacement, and every kind of bad file as an error.

use mbpolicy::{
    DataPoint, Database, Error, FORMAT_VERSION, MAX_OUTCOME_DIM, Params, PointId, Policy, Query,
    Schema, StateKey,
};

fn policy() -> Policy {
    let mut db = Database::new(Schema::paper_local(3));
    for i in 0..40u8 {
        let x = [i as f64 * 0.3, -(i as f64), (i % 7) as f64, 1.5];
        db.push(DataPoint {
            continuous: &x,
            features: &[i % 3, i % 5, 1, i],
            label: i % 5,
            outcome: &[i as f64, 1.0, -2.0],
        })
        .unwrap();
    }
    let params = Params {
        gamma: 0.3,
        neighbours: 4,
        ..Params::default()
    };
    let mut p = Policy::new(db, params).unwrap();
    for s in 0..5u64 {
        for i in (0..40).step_by(3 + s as usize) {
            p.q_table_mut()
                .set(StateKey(s * 1000), PointId(i), (i as f64 - 20.0) * 321.5)
                .unwrap();
        }
    }
    p
}

#[test]
fn round_trip_keeps_everything() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("policy.mbp");
    let mut a = policy();
    a.save(&path).unwrap();
    let mut b = Policy::load(&path).unwrap();
    assert_eq!(a.database(), b.database());
    assert_eq!(a.params(), b.params());
    assert_eq!(a.q_table().states(), b.q_table().states());
    for s in a.q_table().states() {
        assert_eq!(a.q_table().row(s), b.q_table().row(s));
    }
    assert_eq!(b.to_bytes().unwrap(), a.to_bytes().unwrap());
    for s in [0u64, 1000, 2000, 7] {
        let q = Query::new(&[3.0, -5.0, 2.0, 1.0], &[1, 2, 1, 9], StateKey(s));
        assert_eq!(a.decide(&q).unwrap(), b.decide(&q).unwrap());
    }
}

/// A policy with no points yet is a valid policy, and its file reads back.
#[test]
fn an_empty_policy_round_trips() {
    let empty = Policy::new(Database::new(Schema::paper_global(6)), Params::default()).unwrap();
    let back = Policy::from_bytes(&empty.to_bytes().unwrap()).unwrap();
    assert_eq!(back.database().len(), 0);
    assert_eq!(back.database().schema(), empty.database().schema());
}

/// An outcome size no subgoal has is refused by name, through Schema::new (which a file's
/// count goes through too) and through the paper's schemas.
#[test]
fn a_huge_outcome_size_is_an_error_not_an_allocation() {
    let huge = 1usize << 59;
    let refused = |err: Error| {
        assert!(
            matches!(
                err,
                Error::InvalidParameter {
                    name: "outcome_dim",
                    ..
                }
            ),
            "{err}"
        )
    };
    refused(Schema::new(vec![1.0], 0, 0.0, huge).unwrap_err());
    refused(Policy::new(Database::new(Schema::paper_global(huge)), Params::default()).unwrap_err());
    assert!(Schema::new(vec![1.0], 0, 0.0, MAX_OUTCOME_DIM).is_ok());
}

#[test]
fn save_replaces_atomically_and_leaves_no_temporary() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("policy.mbp");
    std::fs::write(&path, b"old content").unwrap();
    // A second name for the old file: a save that rewrote the file in place would change
    // what it reads; a rename leaves the old inode whole.
    let old = dir.path().join("old-link");
    std::fs::hard_link(&path, &old).unwrap();
    policy().save(&path).unwrap();
    assert!(Policy::load(&path).is_ok());
    assert_eq!(std::fs::read(&old).unwrap(), b"old content");
    std::fs::remove_file(&old).unwrap();
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 1, "{names:?}");
    let missing = dir.path().join("no-such-dir").join("p.mbp");
    assert!(matches!(policy().save(&missing), Err(Error::Io { .. })));
    assert!(matches!(
        Policy::load(dir.path().join("absent.mbp")),
        Err(Error::Io { .. })
    ));
    // Neither a directory nor a device (which would be read forever) is a policy file.
    for p in [dir.path(), std::path::Path::new("/dev/zero")] {
        if p.exists() {
            match Policy::load(p) {
                Err(Error::Io { source, .. }) => {
                    assert_eq!(
                        source.kind(),
                        std::io::ErrorKind::InvalidInput,
                        "{}",
                        p.display()
                    )
                }
                other => panic!("{}: expected an I/O error, got {other:?}", p.display()),
            }
        }
    }
}

#[test]
fn every_truncation_is_an_error() {
    let bytes = policy().to_bytes().unwrap();
    for len in 0..bytes.len() {
        match Policy::from_bytes(&bytes[..len]) {
            Err(Error::Truncated { .. }) => {}
            Err(Error::NotAPolicyFile) if len == 0 => {}
            other => panic!("prefix of {len} bytes gave {other:?}"),
        }
    }
}

#[test]
fn every_flipped_byte_is_an_error() {
    let bytes = policy().to_bytes().unwrap();
    for i in 0..bytes.len() {
        let mut bad = bytes.clone();
        bad[i] ^= 0x5a;
        assert!(
            Policy::from_bytes(&bad).is_err(),
            "flipping byte {i} went unnoticed"
        );
    }
    let mut longer = bytes.clone();
    longer.push(0);
    assert!(matches!(
        Policy::from_bytes(&longer),
        Err(Error::Corrupt { .. })
    ));
}

#[test]
fn wrong_magic_and_version_are_named() {
    let bytes = policy().to_bytes().unwrap();
    let mut bad = bytes.clone();
    bad[0] = b'X';
    assert!(matches!(
        Policy::from_bytes(&bad),
        Err(Error::NotAPolicyFile)
    ));
    let mut v2 = bytes.clone();
    v2[8..12].copy_from_slice(&(FORMAT_VERSION + 1).to_le_bytes());
    assert!(matches!(
        Policy::from_bytes(&v2),
        Err(Error::UnsupportedVersion {
            found: 2,
            supported: 1
        })
    ));
    assert!(matches!(
        Policy::from_bytes(b"{\"json\": true}"),
        Err(Error::NotAPolicyFile)
    ));
}

/// A file whose checksum is right but whose content is inconsistent (written by a buggy
/// writer) is still refused: here a Q row naming a point the database does not hold.
#[test]
fn consistent_checksum_but_bad_content_is_an_error() {
    let mut db = Database::new(Schema::new(vec![1.0], 0, 0.0, 0).unwrap());
    db.push(DataPoint {
        continuous: &[0.0],
        features: &[],
        label: 0,
        outcome: &[],
    })
    .unwrap();
    let mut p = Policy::new(db, Params::default()).unwrap();
    p.q_table_mut().set(StateKey(1), PointId(0), 5.0).unwrap();
    let mut bytes = p.to_bytes().unwrap();
    // The last 12 bytes are the row entry (u32 point, f64 value): point 0 → point 7.
    let at = bytes.len() - 12;
    bytes[at..at + 4].copy_from_slice(&7u32.to_le_bytes());
    let fnv = |b: &[u8]| {
        b.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &x| {
            (h ^ x as u64).wrapping_mul(0x0000_0100_0000_01b3)
        })
    };
    let sum = fnv(&bytes[28..]);
    bytes[20..28].copy_from_slice(&sum.to_le_bytes());
    assert!(matches!(
        Policy::from_bytes(&bytes),
        Err(Error::UnknownPoint { point: 7, .. })
    ));
}

/// A Q table edited by hand to name a point the database lacks cannot be saved (it could not be
/// loaded back); a non-finite Q value is refused when set.
#[test]
fn inconsistent_q_tables_are_refused_before_writing() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("policy.mbp");
    let mut p = policy();
    assert!(matches!(
        p.q_table_mut().set(StateKey(3), PointId(1), f64::NAN),
        Err(Error::NotFiniteValue {
            what: "q value",
            ..
        })
    ));
    p.q_table_mut().set(StateKey(3), PointId(99), 1.0).unwrap();
    assert!(matches!(
        p.save(&path),
        Err(Error::UnknownPoint { point: 99, .. })
    ));
    assert!(!path.exists());
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        0,
        "no temporary left behind"
    );
}

/// Every byte of the payload damaged three ways, the header's length and checksum then made to
/// match, as a buggy writer would leave it: never a panic, and what loads is a policy whose
/// numbers are all finite and which writes back the very bytes it was read from.
#[test]
fn a_damaged_payload_with_a_matching_checksum_never_loads_into_nonsense() {
    let bytes = policy().to_bytes().unwrap();
    let fnv = |b: &[u8]| {
        b.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &x| {
            (h ^ x as u64).wrapping_mul(0x0000_0100_0000_01b3)
        })
    };
    let reseal = |mut b: Vec<u8>| {
        let len = (b.len() - 28) as u64;
        b[12..20].copy_from_slice(&len.to_le_bytes());
        let sum = fnv(&b[28..]);
        b[20..28].copy_from_slice(&sum.to_le_bytes());
        b
    };
    let (mut refused, mut loaded) = (0, 0);
    for i in 28..bytes.len() {
        for mask in [0x01u8, 0x80, 0xff] {
            let mut bad = bytes.clone();
            bad[i] ^= mask;
            match Policy::from_bytes(&reseal(bad.clone())) {
                Err(_) => refused += 1,
                Ok(p) => {
                    loaded += 1;
                    let db = p.database();
                    for id in (0..db.len() as u32).map(PointId) {
                        assert!(db.continuous(id).iter().all(|v| v.is_finite()), "byte {i}");
                        assert!(db.outcome(id).iter().all(|v| v.is_finite()), "byte {i}");
                    }
                    for s in p.q_table().states() {
                        assert!(p.q_table().row(s).iter().all(|e| e.value.is_finite()));
                    }
                    assert_eq!(p.to_bytes().unwrap(), reseal(bad), "byte {i} ^ {mask:#x}");
                }
            }
        }
    }
    // Payload cut short, the header made to agree: every length is an error.
    for cut in 28..bytes.len() {
        assert!(
            Policy::from_bytes(&reseal(bytes[..cut].to_vec())).is_err(),
            "cut at {cut}"
        );
    }
    assert!(
        refused > 100 && loaded > 100,
        "{refused} refused, {loaded} loaded"
    );
}
