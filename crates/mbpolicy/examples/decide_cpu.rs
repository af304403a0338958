//! Per-decision CPU time, measured with the thread's own CPU clock rather than wall time, so
//! the figure holds on a shared machine: `cargo run --release -p mbpolicy --example decide_cpu`
//! (optional arguments: representation `gg` or `lg`, `trees` to force the k-d trees,
//! `same-state` to keep every query in one Q-table state, then database sizes).
//!
//! On x86-64 it also prints the core's clock, measured around each round, and the best round
//! in cycles: the project's VM has run the same binary at 2.3 and at 3.7 GHz within an hour,
//! and for work that stays in cache, cycles compare across such phases where nanoseconds do
//! not. They do not correct for the host's other tenants (a burst of contention inflates the
//! cycles too, and memory-bound work, the largest trees, does not scale with the clock).

#[path = "../benches/common/mod.rs"]
mod common;

use std::hint::black_box;

use mbpolicy::{Decision, Query};

/// CPU time of this thread in nanoseconds (`CLOCK_THREAD_CPUTIME_ID`, which the kernel keeps
/// to the nanosecond). Reading `/proc/thread-self/schedstat` instead, as this did before, took
/// an open, a read and a close: several microseconds, which every 256 decisions added 30-40 ns
/// to a 200-point decision's figure.
/// Which clock that is is settled at the first call, so that one run never subtracts a
/// reading of one clock from a reading of the other.
#[cfg(target_os = "linux")]
fn thread_cpu_ns() -> u128 {
    fn read() -> Option<u128> {
        let mut t = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: `t` is a valid timespec for the call to fill.
        let ok = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut t) } == 0;
        ok.then(|| t.tv_sec as u128 * 1_000_000_000 + t.tv_nsec as u128)
    }
    static THREAD_CLOCK: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    if *THREAD_CLOCK.get_or_init(|| read().is_some()) {
        read().unwrap_or_default()
    } else {
        wall_ns()
    }
}

/// Elsewhere, wall time (the figures then include whatever else the machine runs).
#[cfg(not(target_os = "linux"))]
fn thread_cpu_ns() -> u128 {
    wall_ns()
}

/// Nanoseconds since the first call.
fn wall_ns() -> u128 {
    static START: std::sync::OnceLock<std::time::Instant> = std::sync::OnceLock::new();
    START
        .get_or_init(std::time::Instant::now)
        .elapsed()
        .as_nanos()
}

/// The core's clock in GHz: additions that each wait on the one before retire one per cycle,
/// so a chain of them counts cycles. The best of three 5 ms bursts of wall time (a burst that
/// lost the CPU to another thread only reads lower); `None` off x86-64.
fn core_ghz() -> Option<f64> {
    #[cfg(target_arch = "x86_64")]
    {
        let mut best = 0.0f64;
        for _ in 0..3 {
            let t0 = std::time::Instant::now();
            let mut x = 0u64;
            let mut chained = 0u64;
            while t0.elapsed() < std::time::Duration::from_millis(5) {
                for _ in 0..10_000 {
                    // SAFETY: four additions to one register, nothing else.
                    unsafe {
                        std::arch::asm!(
                            "add {x}, 1", "add {x}, 1", "add {x}, 1", "add {x}, 1",
                            x = inout(reg) x,
                            options(nomem, nostack),
                        );
                    }
                }
                chained += 40_000;
            }
            let ns = t0.elapsed().as_nanos() as f64;
            black_box(x);
            best = best.max(chained as f64 / ns);
        }
        Some(best)
    }
    #[cfg(not(target_arch = "x86_64"))]
    None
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
        // Each round runs until at least 250 ms of CPU time have passed, long enough for the
        // host's short bursts of contention to average out, and reads the clock once every 256
        // decisions. MBPOLICY_ITERS fixes the count instead (short runs under valgrind).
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
                let spent = thread_cpu_ns().saturating_sub(t0);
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
        let mut best = f64::INFINITY;
        let mut best_cycles = f64::INFINITY;
        let (mut slowest, mut fastest) = (f64::INFINITY, 0.0f64);
        let mut total = 0usize;
        for _ in 0..5 {
            let before = core_ghz();
            let (ns, count) = round(&mut policy);
            if let (Some(a), Some(b)) = (before, core_ghz()) {
                best_cycles = best_cycles.min(ns * (a + b) / 2.0);
                (slowest, fastest) = (slowest.min(a.min(b)), fastest.max(a.max(b)));
            }
            best = best.min(ns);
            total += count;
        }
        let clock = if best_cycles.is_finite() {
            format!("; {best_cycles:.0} cycles, core at {slowest:.2}-{fastest:.2} GHz")
        } else {
            String::new()
        };
        println!(
            "{name} n = {n:>9}: {:>9.1} ns per decision (CPU time, best of 5 rounds, {total} decisions{clock})",
            best
        );
    }
}
