//! Property tests: the policy's index returns the same primitive, the same neighbours and the
//! same regression as the naive reference, for random databases, queries, Q tables, masks and
//! exclusions.

use mbpolicy::{
    DataPoint, Database, LabelSet, Params, PointId, Policy, QTable, Query, Schema, StateKey,
};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::reference::{self, close};

#[derive(Debug, Clone, Copy)]
struct Shape {
    seed: u64,
    n: usize,
    dim: usize,
    k: usize,
    neighbours: usize,
    /// Integer coordinates make exact ties (and duplicate points) frequent.
    integer: bool,
    /// Nine points in ten get label 0 and the rest labels 1-5, so the leaves of the tree
    /// shared by every label mix a common label with rare ones.
    skewed: bool,
    /// Every coordinate is multiplied by this: tiny ones make keys underflow (1e-20: the f32
    /// pre-filter's squares fall below f32's normal range), large ones widen the pre-filter's
    /// bounds (1e12) or make it give way to the exact pass (1e140, 1e152).
    scale: f64,
}

fn coord(rng: &mut ChaCha8Rng, shape: &Shape) -> f64 {
    let c = if shape.integer {
        rng.random_range(-3i32..=3) as f64
    } else {
        rng.random_range(-20.0..20.0)
    };
    c * shape.scale
}

fn build(shape: Shape) -> (Policy, ChaCha8Rng) {
    let mut rng = ChaCha8Rng::seed_from_u64(shape.seed);
    let k = if shape.dim == 0 {
        shape.k.max(1)
    } else {
        shape.k
    };
    let weights: Vec<f64> = (0..shape.dim)
        .map(|_| [0.0, 0.5, 1.0, 10.0, 100.0][rng.random_range(0..5)])
        .collect();
    let schema = Schema::new(weights, k, [0.0, 1.0, 50.0][rng.random_range(0..3)], 3).unwrap();
    let mut db = Database::new(schema);
    // Codes 64 and 65 collide with 0 and 1 in the index's 64-bit code sets.
    let codes = [0u8, 1, 2, 3, 64, 65];
    for _ in 0..shape.n {
        let x: Vec<f64> = (0..shape.dim).map(|_| coord(&mut rng, &shape)).collect();
        let f: Vec<u8> = (0..k)
            .map(|_| codes[rng.random_range(0..codes.len())])
            .collect();
        let y: Vec<f64> = (0..3).map(|_| rng.random_range(-10.0..10.0)).collect();
        db.push(DataPoint {
            continuous: &x,
            features: &f,
            // Label 63, the last of a label set, now and then.
            label: if shape.skewed && rng.random_bool(0.9) {
                0
            } else if rng.random_bool(0.05) {
                63
            } else {
                rng.random_range(0..6)
            },
            outcome: &y,
        })
        .unwrap();
    }
    let params = Params {
        neighbours: shape.neighbours,
        beta: [1000.0, 10.0, 1.0][rng.random_range(0..3)],
        delta: [10.0, 0.5, 1000.0][rng.random_range(0..3)],
        initial_q: [0.0, 500.0, -300.0][rng.random_range(0..3)],
        ..Params::default()
    };
    let mut q = QTable::new(&params);
    // Q rows for the query state and a neighbouring one: boosted (Q > C), penalised (Q < C),
    // extreme and exactly-C values.
    for state in [StateKey(7), StateKey(8)] {
        let entries = rng.random_range(0..=shape.n);
        for _ in 0..entries {
            let p = PointId(rng.random_range(0..shape.n as u32));
            let v = match rng.random_range(0..5) {
                0 => 0.0,
                1 => rng.random_range(0.0..5000.0),
                2 => rng.random_range(-5000.0..0.0),
                3 => rng.random_range(-1e9..1e9),
                _ => rng.random_range(-3.0..3.0),
            };
            q.set(state, p, v).unwrap();
        }
    }
    (Policy::with_q_table(db, params, q).unwrap(), rng)
}

fn check_queries(shape: Shape, queries: usize) -> Result<(), TestCaseError> {
    let (mut policy, mut rng) = build(shape);
    let db = policy.database().clone();
    let n = db.len();
    let k = db.schema().feature_count();
    let codes = [0u8, 1, 2, 3, 64, 65, 128];
    for _ in 0..queries {
        let x: Vec<f64> = (0..shape.dim).map(|_| coord(&mut rng, &shape)).collect();
        let f: Vec<u8> = (0..k)
            .map(|_| codes[rng.random_range(0..codes.len())])
            .collect();
        let state = StateKey(rng.random_range(6..9));
        let applicable =
            LabelSet(rng.random_range(0..64u64) | (u64::from(rng.random_bool(0.7)) << 63));
        let locked = if rng.random_bool(0.3) {
            Some([0, 1, 2, 3, 4, 5, 63][rng.random_range(0..7)])
        } else {
            None
        };
        let excluded: Vec<PointId> = (0..rng.random_range(0..3))
            .map(|_| PointId(rng.random_range(0..n as u32)))
            .collect();
        let mask: Vec<bool> = (0..n).map(|_| rng.random_bool(0.85)).collect();
        let mut query = Query::new(&x, &f, state)
            .applicable(applicable)
            .locked_out(locked)
            .excluding(&excluded);
        if rng.random_bool(0.5) {
            query = query.point_mask(&mask);
        }
        let slow = reference::decide(&db, policy.params(), policy.q_table(), &query);
        // The flat scan (small databases) and the k-d trees must both agree with the reference.
        for trees in [false, true] {
            policy.search_trees_only(trees);
            let fast = policy.decide(&query).unwrap();
            compare(fast, slow.clone())?;
        }
    }
    Ok(())
}

fn compare(
    fast: Option<mbpolicy::Decision>,
    slow: Option<reference::RefDecision>,
) -> Result<(), TestCaseError> {
    match (fast, slow) {
        (None, None) => {}
        (Some(a), Some(b)) => {
            prop_assert_eq!(a.label, b.label);
            let ids: Vec<PointId> = a.neighbours.iter().map(|nb| nb.point).collect();
            let ref_ids: Vec<PointId> = b.neighbours.iter().map(|nb| nb.0).collect();
            prop_assert_eq!(&ids, &ref_ids);
            prop_assert_eq!(a.chosen, ref_ids[0]);
            // The zips below stop at the shorter side: a short answer must not pass.
            prop_assert_eq!(b.weights.len(), ref_ids.len());
            prop_assert_eq!(a.outcome.len(), b.outcome.len());
            for (nb, (_, key, d2)) in a.neighbours.iter().zip(&b.neighbours) {
                prop_assert!(close(nb.scaled_distance, key.sqrt(), 1e-9));
                prop_assert!(close(nb.distance, d2.sqrt(), 1e-9));
            }
            for (nb, w) in a.neighbours.iter().zip(&b.weights) {
                prop_assert!(close(nb.weight, *w, 1e-9));
            }
            for (o, r) in a.outcome.iter().zip(&b.outcome) {
                prop_assert!(close(*o, *r, 1e-6), "outcome {} vs reference {}", o, r);
            }
        }
        (a, b) => prop_assert!(false, "fast {:?} vs reference {:?}", a, b),
    }
    Ok(())
}

/// `cases` cases from a fixed seed, so a run can be repeated and a failure reproduced
/// (`PROPTEST_RNG_0x6d62_706f` picks another seed).
fn fixed_seed(cases: u32) -> ProptestConfig {
    let mut config = ProptestConfig::with_cases(cases);
    if matches!(config.rng_seed, proptest::test_runner::RngSeed::Random) {
        config.rng_seed = proptest::test_runner::RngSeed::Fixed(0x6d62_706f);
    }
    config
}

proptest! {
    #![proptest_config(fixed_seed(200))]

    #[test]
    fn index_matches_reference_small(
        seed in any::<u64>(), n in 1usize..120, dim in 0usize..=6, k in 0usize..=4,
        neighbours in prop::sample::select(vec![1usize, 2, 3, 5, 9, 17, 64]), integer in any::<bool>(),
        scale in prop::sample::select(vec![1.0, 1.0, 1e-150, 1e-20, 1e12, 1e140, 1e152]),
    ) {
        check_queries(Shape { seed, n, dim, k, neighbours, integer, skewed: false, scale }, 20)?;
    }

    #[test]
    fn index_matches_reference_large(
        seed in any::<u64>(), n in 200usize..3000, dim in 1usize..=6, k in 0usize..=4,
        neighbours in prop::sample::select(vec![1usize, 3, 8, 12, 20, 64]), integer in any::<bool>(),
    ) {
        check_queries(Shape { seed, n, dim, k, neighbours, integer, skewed: false, scale: 1.0 }, 10)?;
    }

    /// Phase 1 searches one tree over every label, pruning subtrees without an applicable
    /// label and masking the others inside mixed leaves; phase 2 searches the chosen label's
    /// own tree. A dominant label beside rare ones, with masks that drop the dominant one or
    /// keep only a rare one, makes both the pruning and the masking decide the answer.
    #[test]
    fn shared_tree_matches_reference_with_rare_labels(
        seed in any::<u64>(), n in 1025usize..2500, dim in 1usize..=6, k in 0usize..=4,
        neighbours in 1usize..=5, integer in any::<bool>(),
    ) {
        check_queries(Shape { seed, n, dim, k, neighbours, integer, skewed: true, scale: 1.0 }, 10)?;
    }
}

/// Decisions in one state, then in another, then back: the cached scale factors follow the
/// state and every update of Q.
#[test]
fn cache_follows_states_and_updates() {
    let shape = Shape {
        seed: 3,
        n: 500,
        dim: 4,
        k: 2,
        neighbours: 3,
        integer: false,
        skewed: false,
        scale: 1.0,
    };
    let (mut policy, mut rng) = build(shape);
    for step in 0..300 {
        let x: Vec<f64> = (0..4).map(|_| rng.random_range(-20.0..20.0)).collect();
        let f = [rng.random_range(0..4u8), rng.random_range(0..4u8)];
        let state = StateKey(rng.random_range(6..10));
        let query = Query::new(&x, &f, state);
        // Alternate the flat scan and the trees: each keeps its own cached scale factors.
        policy.search_trees_only(step % 2 == 1);
        let fast = policy.decide(&query).unwrap().unwrap();
        let db = policy.database().clone();
        let slow = reference::decide(&db, policy.params(), policy.q_table(), &query).unwrap();
        let ids: Vec<PointId> = fast.neighbours.iter().map(|nb| nb.point).collect();
        let ref_ids: Vec<PointId> = slow.neighbours.iter().map(|nb| nb.0).collect();
        assert_eq!(ids, ref_ids, "step {step}");
        let reward = rng.random_range(-60_000.0..20_000.0);
        policy
            .update(&fast, reward, mbpolicy::Next::Value(0.0))
            .unwrap();
    }
}

/// Shapes beyond the AVX-512 scan's limits (9 dimensions, 8 features) take the portable flat
/// scan; it must agree with the reference too.
#[test]
fn portable_scan_matches_reference() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for (dim, k) in [(9usize, 0usize), (2, 8), (9, 8)] {
        let weights: Vec<f64> = (0..dim).map(|j| [1.0, 10.0, 0.5][j % 3]).collect();
        let mut db = Database::new(Schema::new(weights, k, 5.0, 2).unwrap());
        for _ in 0..300 {
            let x: Vec<f64> = (0..dim)
                .map(|_| rng.random_range(-3i32..=3) as f64)
                .collect();
            let f: Vec<u8> = (0..k).map(|_| rng.random_range(0..3u8)).collect();
            let y = [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)];
            db.push(DataPoint {
                continuous: &x,
                features: &f,
                label: rng.random_range(0..4),
                outcome: &y,
            })
            .unwrap();
        }
        let params = Params::default();
        let mut q = QTable::new(&params);
        for _ in 0..100 {
            let p = PointId(rng.random_range(0..300));
            q.set(StateKey(1), p, rng.random_range(-3000.0..3000.0))
                .unwrap();
        }
        let mut policy = Policy::with_q_table(db.clone(), params, q).unwrap();
        for _ in 0..100 {
            let x: Vec<f64> = (0..dim)
                .map(|_| rng.random_range(-3i32..=3) as f64)
                .collect();
            let f: Vec<u8> = (0..k).map(|_| rng.random_range(0..3u8)).collect();
            let excluded = [PointId(rng.random_range(0..300))];
            let query = Query::new(&x, &f, StateKey(rng.random_range(0..3)))
                .applicable(LabelSet(0b1011))
                .excluding(&excluded);
            let slow = reference::decide(&db, policy.params(), policy.q_table(), &query);
            let fast = policy.decide(&query).unwrap();
            compare(fast, slow).unwrap();
        }
    }
}
