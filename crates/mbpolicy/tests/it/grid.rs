//! The grid discretiser that turns a continuous global state into a Q-table key.

use mbpolicy::{Error, GridAxis, GridDiscretiser, StateKey};

fn grid() -> GridDiscretiser {
    // x over [0, 27.6) cm in 2 cm cells (14), y over [0, 23.1) cm (12), vx, vy over ±30 cm/s (4 each).
    GridDiscretiser::new(
        vec![
            GridAxis::with_width(0.0, 27.6, 2.0).unwrap(),
            GridAxis::with_width(0.0, 23.1, 2.0).unwrap(),
            GridAxis::new(-30.0, 30.0, 4),
            GridAxis::new(-30.0, 30.0, 4),
        ],
        0,
    )
    .unwrap()
}

#[test]
fn cells_and_keys() {
    let g = grid();
    assert_eq!(g.axes()[0].cells, 14);
    assert_eq!(g.axes()[1].cells, 12);
    assert_eq!(g.cells(&[0.5, 2.5, -29.0, 16.0]).unwrap(), vec![0, 1, 0, 3]);
    // Mixed radix: 0 + 1·14 + 0·168 + 3·672.
    assert_eq!(
        g.key(&[0.5, 2.5, -29.0, 16.0]).unwrap(),
        StateKey(14 + 3 * 672)
    );
    assert_eq!(
        g.key(&[0.5, 2.5, -29.0, 16.0]).unwrap(),
        g.key(&[1.9, 3.9, -16.0, 29.9]).unwrap()
    );
    assert_ne!(
        g.key(&[0.5, 2.5, 0.0, 0.0]).unwrap(),
        g.key(&[2.5, 0.5, 0.0, 0.0]).unwrap()
    );
    // Outside the grid: clamped to the edge cells.
    assert_eq!(
        g.cells(&[-5.0, 99.0, -100.0, 100.0]).unwrap(),
        vec![0, 11, 0, 3]
    );
}

#[test]
fn every_cell_has_its_own_key() {
    let g = GridDiscretiser::new(
        vec![GridAxis::new(0.0, 3.0, 3), GridAxis::new(0.0, 2.0, 2)],
        1,
    )
    .unwrap();
    let mut keys = std::collections::BTreeSet::new();
    for x in [0.5, 1.5, 2.5] {
        for y in [0.5, 1.5] {
            for c in [0u8, 1, 255] {
                keys.insert(g.key_with_codes(&[x, y], &[c]).unwrap());
            }
        }
    }
    assert_eq!(keys.len(), 18);
}

#[test]
fn bad_grids_and_states_are_errors() {
    assert!(matches!(
        GridDiscretiser::new(vec![GridAxis::new(1.0, 1.0, 3)], 0),
        Err(Error::InvalidParameter { name: "axes", .. })
    ));
    assert!(matches!(
        GridDiscretiser::new(vec![GridAxis::new(0.0, 1.0, 0)], 0),
        Err(Error::InvalidParameter { name: "axes", .. })
    ));
    // Finite bounds, infinite width: every value would fall in cell 0.
    assert!(matches!(
        GridDiscretiser::new(vec![GridAxis::new(-1e308, 1e308, 10)], 0),
        Err(Error::InvalidParameter { name: "axes", .. })
    ));
    assert!(matches!(
        GridDiscretiser::new(vec![GridAxis::new(0.0, 1.0, u32::MAX); 3], 0),
        Err(Error::GridTooLarge { .. })
    ));
    assert!(matches!(
        GridAxis::with_width(0.0, 1.0, 0.0),
        Err(Error::InvalidParameter { name: "width", .. })
    ));
    let g = grid();
    assert!(matches!(
        g.key(&[0.0; 3]),
        Err(Error::LengthMismatch { what: "state", .. })
    ));
    assert!(matches!(
        g.key(&[0.0, f64::NAN, 0.0, 0.0]),
        Err(Error::NotFinite {
            what: "state",
            index: 1,
            ..
        })
    ));
    assert!(matches!(
        g.key_with_codes(&[0.0; 4], &[1]),
        Err(Error::LengthMismatch { what: "codes", .. })
    ));
}

#[test]
fn a_huge_code_count_is_refused_at_once() {
    // Counted code by code, 2^62 codes took ~4e18 iterations: a hang, not an error.
    let one = || vec![GridAxis::new(0.0, 1.0, 1)];
    for codes in [8, 1 << 32, 1 << 62, usize::MAX] {
        assert!(
            matches!(
                GridDiscretiser::new(one(), codes),
                Err(Error::GridTooLarge { .. })
            ),
            "{codes} codes"
        );
    }
    // 256^7 cells still fit a 64-bit key.
    assert_eq!(GridDiscretiser::new(one(), 7).unwrap().code_count(), 7);
    let err = GridDiscretiser::new(vec![GridAxis::new(0.0, 1.0, 2)], 8).unwrap_err();
    assert!(err.to_string().contains("36893488147419103232"), "{err}");
}
