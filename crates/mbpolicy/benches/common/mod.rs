//! Generators shared by the benches: databases and queries shaped like the paper's marble maze.

use mbpolicy::{
    DataPoint, Database, GridAxis, GridDiscretiser, LabelSet, Params, PointId, Policy, Schema,
    StateKey,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Primitive counts the paper observed (Roll To Corner, Roll Off Wall, Roll From Wall, Guide,
/// Corner): labels are drawn with these frequencies.
const LABEL_COUNTS: [u32; 5] = [34, 36, 12, 105, 20];

fn label(rng: &mut ChaCha8Rng) -> u8 {
    let total: u32 = LABEL_COUNTS.iter().sum();
    let mut r = rng.random_range(0..total);
    for (l, &c) in LABEL_COUNTS.iter().enumerate() {
        if r < c {
            return l as u8;
        }
        r -= c;
    }
    4
}

/// A global state (x, y, vx, vy, θx, θy) in the paper's units: cm over a 27.6 × 23.1 cm board,
/// cm/s, degrees.
fn global_state(rng: &mut ChaCha8Rng) -> [f64; 6] {
    let v = |rng: &mut ChaCha8Rng| (0..4).map(|_| rng.random_range(-5.0..5.0)).sum::<f64>();
    [
        rng.random_range(0.0..27.6),
        rng.random_range(0.0..23.1),
        v(rng),
        v(rng),
        rng.random_range(-10.0..10.0),
        rng.random_range(-10.0..10.0),
    ]
}

/// The grid that keys Q by global state: 1 cm cells in position, 4 velocity cells per axis.
pub fn grid() -> GridDiscretiser {
    GridDiscretiser::new(
        vec![
            GridAxis::with_width(0.0, 27.6, 1.0).unwrap(),
            GridAxis::with_width(0.0, 23.1, 1.0).unwrap(),
            GridAxis::new(-20.0, 20.0, 4),
            GridAxis::new(-20.0, 20.0, 4),
        ],
        0,
    )
    .unwrap()
}

/// One prepared decision: the query, its state key and the point used last (excluded).
pub struct BenchQuery {
    pub x: [f64; 6],
    pub state: StateKey,
    pub excluded: [PointId; 1],
}

/// A GG policy over `n` points, and `queries` queries. Every query's state has a Q row as
/// practice leaves it: entries for points used there (near the query), some rewarded (Q > C,
/// pulled closer), some punished (Q < C, pushed away), e.g. after falling into a hole.
pub fn gg(n: usize, queries: usize, seed: u64) -> (Policy, Vec<BenchQuery>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut db = Database::new(Schema::paper_global(4));
    for _ in 0..n {
        let x = global_state(&mut rng);
        let y = [
            x[0] + rng.random_range(-3.0..3.0),
            x[1] + rng.random_range(-3.0..3.0),
            1.0,
            2.0,
        ];
        db.push(DataPoint {
            continuous: &x,
            features: &[],
            label: label(&mut rng),
            outcome: &y,
        })
        .unwrap();
    }
    let mut policy = Policy::new(db, Params::default()).unwrap();
    let grid = grid();
    let mut out = Vec::with_capacity(queries);
    for _ in 0..queries {
        // Queries sit near stored experience, as a practising agent's do.
        let base = PointId(rng.random_range(0..n as u32));
        let p = policy.database().continuous(base).to_vec();
        let x = [
            (p[0] + rng.random_range(-1.0..1.0)).clamp(0.0, 27.6),
            (p[1] + rng.random_range(-1.0..1.0)).clamp(0.0, 23.1),
            p[2] + rng.random_range(-2.0..2.0),
            p[3] + rng.random_range(-2.0..2.0),
            p[4] + rng.random_range(-1.0..1.0),
            p[5] + rng.random_range(-1.0..1.0),
        ];
        let state = grid.key(&x[..4]).unwrap();
        // Practice touched the points near this state (3 per visit) and a few random ones.
        for j in 0..24u32 {
            let pid = if j < 12 {
                PointId(((base.0 as usize + j as usize) % n) as u32)
            } else {
                PointId(rng.random_range(0..n as u32))
            };
            let q = if rng.random_bool(0.5) {
                rng.random_range(0.0..3000.0)
            } else {
                rng.random_range(-50_000.0..0.0)
            };
            policy.q_table_mut().set(state, pid, q).unwrap();
        }
        out.push(BenchQuery {
            x,
            state,
            excluded: [PointId(rng.random_range(0..n as u32))],
        });
    }
    (policy, out)
}

/// One prepared LG decision: local continuous part and features, the global state's key and
/// the point used last (excluded).
pub struct LocalQuery {
    pub x: [f64; 4],
    pub features: [u8; 4],
    pub state: StateKey,
    pub excluded: [PointId; 1],
}

/// A local state: (v_forward, v_left, θ_forward, θ_left) in cm/s and degrees, and what lies in
/// each of the four directions (forward, left, reverse, right) as one of four codes.
fn local_state(rng: &mut ChaCha8Rng) -> ([f64; 4], [u8; 4]) {
    let v = |rng: &mut ChaCha8Rng| (0..4).map(|_| rng.random_range(-5.0..5.0)).sum::<f64>();
    let x = [
        v(rng),
        v(rng),
        rng.random_range(-10.0..10.0),
        rng.random_range(-10.0..10.0),
    ];
    let f = [
        rng.random_range(0..4u8),
        rng.random_range(0..4u8),
        rng.random_range(0..4u8),
        rng.random_range(0..4u8),
    ];
    (x, f)
}

/// An LG policy (local database, Q keyed by the discretised global state) over `n` points, and
/// `queries` queries whose states hold Q rows as in [`gg`].
pub fn lg(n: usize, queries: usize, seed: u64) -> (Policy, Vec<LocalQuery>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut db = Database::new(Schema::paper_local(2));
    for _ in 0..n {
        let (x, f) = local_state(&mut rng);
        let y = [rng.random_range(0.0..10.0), rng.random_range(-3.0..3.0)];
        db.push(DataPoint {
            continuous: &x,
            features: &f,
            label: label(&mut rng),
            outcome: &y,
        })
        .unwrap();
    }
    let mut policy = Policy::new(db, Params::default()).unwrap();
    let grid = grid();
    let mut out = Vec::with_capacity(queries);
    for _ in 0..queries {
        let base = PointId(rng.random_range(0..n as u32));
        let p = policy.database().continuous(base).to_vec();
        let mut features = [0u8; 4];
        features.copy_from_slice(policy.database().features(base));
        // One direction seen differently from the stored point, half of the time.
        if rng.random_bool(0.5) {
            features[rng.random_range(0..4)] = rng.random_range(0..4u8);
        }
        let x = [
            p[0] + rng.random_range(-2.0..2.0),
            p[1] + rng.random_range(-2.0..2.0),
            p[2] + rng.random_range(-1.0..1.0),
            p[3] + rng.random_range(-1.0..1.0),
        ];
        let g = global_state(&mut rng);
        let state = grid.key(&g[..4]).unwrap();
        for j in 0..24u32 {
            let pid = if j < 12 {
                PointId(((base.0 as usize + j as usize) % n) as u32)
            } else {
                PointId(rng.random_range(0..n as u32))
            };
            let q = if rng.random_bool(0.5) {
                rng.random_range(0.0..3000.0)
            } else {
                rng.random_range(-50_000.0..0.0)
            };
            policy.q_table_mut().set(state, pid, q).unwrap();
        }
        out.push(LocalQuery {
            x,
            features,
            state,
            excluded: [PointId(rng.random_range(0..n as u32))],
        });
    }
    (policy, out)
}

/// The applicability mask of the benches: every primitive but Corner (label 4), as after the
/// Corner rule fired.
pub fn applicable() -> LabelSet {
    LabelSet::from_labels(&[0, 1, 2, 3]).unwrap()
}
