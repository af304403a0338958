//! One whole decision (select the primitive, regress its subgoal: Q scaling, an applicability
//! mask, an excluded point, a state change) at database sizes from 200 to 2 000 000 points, and
//! one Q update (equation 3). `decide_gg` is the global representation (6 continuous
//! dimensions), `decide_lg` the local one (4 continuous dimensions and 4 direction features)
//! with Q keyed by the global state. Inputs are built outside the timed loop.

mod common;

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use mbpolicy::{Decision, Next, Query};

const SIZES: [usize; 5] = [200, 2_000, 20_000, 200_000, 2_000_000];

fn decide(c: &mut Criterion) {
    let mut group = c.benchmark_group("decide_gg");
    group.throughput(Throughput::Elements(1));
    for &n in &SIZES {
        let mut built = None;
        group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, &n| {
            // Built on first use, so a filtered run builds only the sizes it measures, and
            // once: criterion calls this closure again for every sample.
            let (policy, queries) = built.get_or_insert_with(|| common::gg(n, 512, 42));
            let labels = common::applicable();
            let mut out = Decision::default();
            let mut i = 0usize;
            b.iter(|| {
                let bq = &queries[i % queries.len()];
                i += 1;
                let q = Query::new(&bq.x, &[], bq.state)
                    .applicable(labels)
                    .excluding(&bq.excluded);
                black_box(policy.decide_into(black_box(&q), &mut out).unwrap());
            })
        });
    }
    group.finish();
}

fn decide_lg(c: &mut Criterion) {
    let mut group = c.benchmark_group("decide_lg");
    group.throughput(Throughput::Elements(1));
    for &n in &SIZES {
        let mut built = None;
        group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, &n| {
            let (policy, queries) = built.get_or_insert_with(|| common::lg(n, 512, 43));
            let labels = common::applicable();
            let mut out = Decision::default();
            let mut i = 0usize;
            b.iter(|| {
                let bq = &queries[i % queries.len()];
                i += 1;
                let q = Query::new(&bq.x, &bq.features, bq.state)
                    .applicable(labels)
                    .excluding(&bq.excluded);
                black_box(policy.decide_into(black_box(&q), &mut out).unwrap());
            })
        });
    }
    group.finish();
}

fn update(c: &mut Criterion) {
    let (mut policy, queries) = common::gg(2_000, 64, 7);
    let labels = common::applicable();
    let decisions: Vec<Decision> = queries
        .iter()
        .map(|bq| {
            let q = Query::new(&bq.x, &[], bq.state).applicable(labels);
            policy.decide(&q).unwrap().unwrap()
        })
        .collect();
    let mut i = 0usize;
    c.bench_function("q_update", |b| {
        b.iter(|| {
            let d = &decisions[i % decisions.len()];
            let next = &decisions[(i + 1) % decisions.len()];
            i += 1;
            black_box(
                policy
                    .update(black_box(d), -1500.0, Next::Decision(next))
                    .unwrap(),
            );
        })
    });
}

criterion_group!(benches, decide, decide_lg, update);
criterion_main!(benches);
