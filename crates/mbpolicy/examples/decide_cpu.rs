//! Per-decision CPU time, measured with the thread's own CPU clock rather than wall time, so
//! the figure holds on a shared machine: `cargo run --release -p mbpolicy --example decide_cpu`
//! (optional arguments: representation `gg` or `lg`, `trees` to force the k-d trees,
//! `same-state` to keep every query in one Q-table state, `pages-ab` to compare the index in
//! huge pages with a copy in ordinary pages in alternating rounds, then database sizes).

#[path = "../benches/common/mod.rs"]
mod common;

use std::hint::black_box;

use mbpolicy::{Decision, Query};

/// CPU time of this thread in nanoseconds.
fn thread_cpu_ns() -> u128 {
    // /proc/thread-self/schedstat: on-CPU nanoseconds first.
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse().ok())
        .unwrap_or(0)
}

/// The process's transparent huge pages in kB (0 where /proc does not say).
fn anon_huge_kib() -> u64 {
    std::fs::read_to_string("/proc/self/smaps_rollup")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("AnonHugePages:"))?
                .split_whitespace()
                .nth(1)?
                .parse()
                .ok()
        })
        .unwrap_or(0)
}

/// The median of `v` (sorted in place).
fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    if v.len().is_multiple_of(2) {
        (v[m - 1] + v[m]) / 2.0
    } else {
        v[m]
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let lg = args.iter().any(|a| a == "lg");
    // `trees`: search the k-d trees even where the flat scan would be used.
    let trees = args.iter().any(|a| a == "trees");
    let sizes: Vec<usize> = args
        .iter()
        .filter_map(|a| a.parse().ok())
        .collect::<Vec<_>>();
    let sizes = if sizes.is_empty() {
        vec![200, 2_000, 20_000, 200_000, 2_000_000]
    } else {
        sizes
    };
    let labels = common::applicable();
    // `same-state`: every query in the first query's state, so no decision changes the Q row
    // in use (the bench's queries each have their own state).
    let same = args.iter().any(|a| a == "same-state");
    // `pages-ab`: alternate rounds between the policy (index in huge pages where the kernel
    // grants them) and a clone of it in ordinary pages.
    let pages_ab = args.iter().any(|a| a == "pages-ab");
    for n in sizes {
        let (mut policy, qs): (_, Vec<(Vec<f64>, Vec<u8>, _, _)>) = if lg {
            let (p, q) = common::lg(n, 512, 43);
            let q = q
                .iter()
                .map(|b| (b.x.to_vec(), b.features.to_vec(), b.state, b.excluded))
                .collect();
            (p, q)
        } else {
            let (p, q) = common::gg(n, 512, 42);
            let q = q
                .iter()
                .map(|b| (b.x.to_vec(), Vec::new(), b.state, b.excluded))
                .collect();
            (p, q)
        };
        policy.search_trees_only(trees);
        let mut out = Decision::default();
        // The thread's CPU clock advances in scheduler ticks (4 ms here), so each round runs
        // until at least 250 ms of CPU time have passed: the tick then blurs a round's figure
        // by under 2 %. MBPOLICY_ITERS fixes the count instead (short runs under valgrind).
        let fixed: Option<usize> = std::env::var("MBPOLICY_ITERS")
            .ok()
            .and_then(|v| v.parse().ok());
        let mut i = 0usize;
        // One round: decisions until at least 250 ms of CPU time have passed; returns the CPU
        // time per decision and the count.
        let mut round = |policy: &mut mbpolicy::Policy| -> (f64, usize) {
            let t0 = thread_cpu_ns();
            let mut count = 0usize;
            loop {
                for _ in 0..256 {
                    let (x, f, s, e) = &qs[i % qs.len()];
                    i += 1;
                    let s = if same { &qs[0].2 } else { s };
                    let q = Query::new(x, f, *s).applicable(labels).excluding(e);
                    black_box(policy.decide_into(black_box(&q), &mut out).unwrap());
                }
                count += 256;
                let spent = thread_cpu_ns() - t0;
                let done = match fixed {
                    Some(n) => count >= n,
                    None => spent >= 250_000_000,
                };
                if done {
                    return (spent as f64 / count as f64, count);
                }
            }
        };
        let name = if lg { "lg" } else { "gg" };
        if pages_ab {
            // A clone holds the same arrays in fresh allocations, which nothing advises for
            // huge pages: rounds alternate between the two, so drift in the machine's load
            // hits both alike.
            let huge_before = anon_huge_kib();
            let mut plain = policy.clone();
            let huge_after = anon_huge_kib();
            let (mut huge, mut small) = (Vec::new(), Vec::new());
            for r in 0..12 {
                if r % 2 == 0 {
                    huge.push(round(&mut policy).0);
                } else {
                    small.push(round(&mut plain).0);
                }
            }
            println!(
                "{name} n = {n:>9}: huge pages {:>9.1} ns median ({:.1} best), 4 KiB pages {:>9.1} ns median ({:.1} best); 6 alternating rounds each; AnonHugePages {huge_before} kB, {huge_after} kB after the clone",
                median(&mut huge),
                huge.iter().copied().fold(f64::INFINITY, f64::min),
                median(&mut small),
                small.iter().copied().fold(f64::INFINITY, f64::min),
            );
            continue;
        }
        let mut best = f64::INFINITY;
        let mut total = 0usize;
        for _ in 0..5 {
            let (ns, count) = round(&mut policy);
            best = best.min(ns);
            total += count;
        }
        println!(
            "{name} n = {n:>9}: {:>9.1} ns per decision (CPU time, best of 5 rounds, {total} decisions)",
            best
        );
    }
}
