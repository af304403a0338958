"""Cost of one policy decision and one simulator step called from Python (a benchmark, not a test).

Prints, per call:
- ``decide``: one ``Policy.decide`` from Python (GG representation, 200 points, a float64 query
  array, a state key), against the same decisions made in one Rust loop (``decide_many``, no
  Python between them): the difference is the binding's overhead. Target: <= 2 us per call.
- the plain numpy look-up at 200 points (weighted distances and argmin), for scale.
- ``step``: one ``Simulator.step`` from Python (returning the observation and true-state arrays
  and the event list) against ``run_steps`` (the same commands and steps in Rust loops): the
  difference is the binding's overhead per step. Target: <= 1 us.

Run after ``maturin develop`` (the workspace's dev profile), from the repository root:

    .venv/bin/python py/bench/bench_decision.py

The Python and the Rust-loop variants run interleaved, repeat by repeat, so machine load hits both
alike. Each line gives the best repeat (least disturbed) and the median; the overhead is taken from
the best repeats. On a loaded machine the medians spread, the best repeats much less.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time
from collections.abc import Callable

import numpy as np

import marblemaze as mm


def interleaved(
    a: Callable[[], object], b: Callable[[], object], ops: int, repeats: int
) -> tuple[list[float], list[float]]:
    """Seconds per operation of `a` and of `b` (each doing `ops` operations), alternating."""
    ta, tb = [], []
    for _ in range(repeats):
        t0 = time.perf_counter_ns()
        a()
        t1 = time.perf_counter_ns()
        b()
        t2 = time.perf_counter_ns()
        ta.append((t1 - t0) / ops * 1e-9)
        tb.append((t2 - t1) / ops * 1e-9)
    return ta, tb


def fmt(t: list[float]) -> str:
    return f"best {min(t) * 1e6:8.3f} us, median {statistics.median(t) * 1e6:8.3f} us"


def policy_of(points: int, rng: np.random.Generator) -> tuple[mm.Policy, np.ndarray, np.ndarray]:
    """A GG policy like the simulator study's: positions cm, velocities cm/s, angles degrees."""
    scale = np.array([27.6, 23.1, 10.0, 10.0, 10.0, 10.0])
    x = rng.uniform(size=(points, 6)) * scale - [0, 0, 5, 5, 5, 5]
    labels = rng.integers(0, 5, size=points).astype(np.uint8)
    outcomes = rng.normal(size=(points, 4))
    p = mm.Policy.paper_global(x, labels, outcomes)
    queries = x[rng.integers(0, points, size=1000)] + rng.normal(scale=0.3, size=(1000, 6))
    states = rng.integers(0, 50, size=1000).astype(np.uint64)
    # Give the visited states Q rows, half rewarded and half punished, as practice would.
    for i in range(200):
        d = p.decide(queries[i], None, int(states[i]))
        if d is not None:
            p.update(d, 2000.0 if i % 2 else -2000.0, 0.0)
    return p, queries, states


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--points", type=int, default=200)
    ap.add_argument("--calls", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=25)
    args = ap.parse_args()
    rng = np.random.default_rng(7)

    print(
        f"marblemaze {mm.__version__}, Python {platform.python_version()}, {platform.machine()}, "
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}"
    )

    # --- policy decision ---
    p, queries, states = policy_of(args.points, rng)
    n = args.calls
    qs = [np.ascontiguousarray(q) for q in queries[:n]]
    ss = [int(s) for s in states[:n]]
    batch_q = np.ascontiguousarray(queries[:n])
    batch_s = np.ascontiguousarray(states[:n])

    def python_calls() -> None:
        decide = p.decide
        for q, s in zip(qs, ss, strict=True):
            decide(q, None, s)

    py_d, rust_d = interleaved(python_calls, lambda: p.decide_many(batch_q, None, batch_s), n, args.repeats)
    print(f"\nPolicy.decide, GG, {args.points} points, N = 3, {n} queries per repeat:")
    print(f"  from Python, one call      {fmt(py_d)}   target <= 2 us")
    print(f"  in one Rust loop (batch)   {fmt(rust_d)}")
    print(f"  binding overhead per call  {(min(py_d) - min(rust_d)) * 1e6:8.3f} us")

    # The overhead alone: a one-point policy, whose Rust decision is a few tens of ns.
    tiny = mm.Policy.paper_global(queries[:1].copy(), np.zeros(1, dtype=np.uint8), np.zeros((1, 4)))

    def tiny_python_calls() -> None:
        decide = tiny.decide
        for q, s in zip(qs, ss, strict=True):
            decide(q, None, s)

    tiny_py, tiny_rust = interleaved(tiny_python_calls, lambda: tiny.decide_many(batch_q, None, batch_s), n, args.repeats)
    print(f"  one-point policy from Python {fmt(tiny_py)}")
    print(f"  one-point policy, Rust loop  {fmt(tiny_rust)}")
    print(f"  binding overhead per call  {(min(tiny_py) - min(tiny_rust)) * 1e6:8.3f} us  (from the one-point policy)")

    w = np.array([100.0, 100.0, 1.0, 1.0, 1.0, 1.0])
    data = rng.uniform(size=(args.points, 6))
    q0 = data[0] + 0.01

    def numpy_lookups() -> None:
        for _ in range(n):
            int(np.argmin(((data - q0) ** 2) @ w))

    np_t, _ = interleaved(numpy_lookups, lambda: None, n, args.repeats)
    print(f"  numpy weighted scan + argmin at {args.points} points: {fmt(np_t)}")

    # --- simulator step ---
    sim = mm.Simulator("A", seed=1)
    sim.set_recording(False)
    steps, chunk = 600, 30  # 10 s of game; one command held for each chunk of 30 steps
    # The board tilts round a slow circle (3 degrees) so the marble keeps rolling along walls.
    phase = np.linspace(0.0, 4.0 * np.pi, steps // chunk)
    tilt = np.radians(3.0)
    actions = [np.array([tilt * np.cos(t), tilt * np.sin(t)]) for t in phase]

    def python_steps() -> None:
        sim.reset(seed=1)
        step = sim.step
        for a in actions:
            for _ in range(chunk):
                step(a)

    def rust_steps() -> None:
        sim.reset(seed=1)
        for a in actions:
            sim.run_steps(a, chunk)

    py_s, rust_s = interleaved(python_steps, rust_steps, steps, args.repeats)
    print(f"\nSimulator.step, board A, marble rolling, {steps} steps per repeat (Rust loops of {chunk}):")
    print(f"  from Python, one call      {fmt(py_s)}")
    print(f"  in Rust loops              {fmt(rust_s)}")
    print(f"  difference                 {(min(py_s) - min(rust_s)) * 1e6:8.3f} us  (within the noise of the Rust step)")

    # The overhead alone: once the game is over the Rust step returns at once, so a Python step
    # costs only its conversions (the action in; the observation, true state and events out).
    over = mm.Simulator("A", config={"rules": {"max_game_time": 0.05}}, seed=1)
    over.run_steps((0.0, 0.0), 10)
    assert over.is_done
    a0 = actions[0]

    def finished_steps() -> None:
        step = over.step
        for _ in range(steps):
            step(a0)

    def finished_rust() -> None:
        over.run_steps(a0, steps)

    fin_py, fin_rust = interleaved(finished_steps, finished_rust, steps, args.repeats)
    print(f"  finished game, from Python {fmt(fin_py)}")
    print(f"  finished game, Rust loop   {fmt(fin_rust)}")
    print(f"  binding overhead per step  {(min(fin_py) - min(fin_rust)) * 1e6:8.3f} us   target <= 1 us")


if __name__ == "__main__":
    main()
