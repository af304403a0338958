"""mbpolicy seen from Python: selection, regression, Q learning, batch decisions, files, errors."""

from pathlib import Path

import numpy as np
import pytest

import marblemaze as mm


def small_local_policy(**params: float) -> mm.Policy:
    continuous = np.array([[3.0, 0.0, 2.0, 0.0], [3.5, 0.2, 2.5, 0.0], [0.0, 0.0, 0.0, 0.0]])
    features = np.array([[1, 0, 1, 2], [1, 0, 1, 2], [3, 3, 1, 1]], dtype=np.uint8)
    labels = np.array([0, 0, 4], dtype=np.uint8)
    outcomes = np.array([[4.0, 1.0], [6.0, 1.0], [0.0, 0.0]])
    return mm.Policy.paper_local(continuous, features, labels, outcomes, **params)


def test_decide_selects_and_regresses() -> None:
    p = small_local_policy()
    assert len(p) == 3
    assert p.params == {"initial_q": 0.0, "beta": 1000.0, "gamma": 0.1, "neighbours": 3, "delta": 10.0}
    d = p.decide(np.array([3.2, 0.1, 2.2, 0.0]), np.array([1, 0, 1, 2], dtype=np.uint8), 17)
    assert d is not None
    assert (d.label, d.chosen, d.state) == (0, 0, 17)
    nb = d.neighbours
    assert nb["point"].tolist() == [0, 1]
    assert nb["weight"].sum() == pytest.approx(1.0)
    assert nb["distance"][0] <= nb["distance"][1]
    # Equation 1: the kernel-weighted mean of the two points' outcomes.
    assert d.outcome == pytest.approx(nb["weight"] @ np.array([[4.0, 1.0], [6.0, 1.0]]))
    # Lists and bytes work as queries too; the result is the same.
    d2 = p.decide([3.2, 0.1, 2.2, 0.0], bytes([1, 0, 1, 2]), 17)
    assert d2 is not None and d2.outcome.tolist() == d.outcome.tolist()
    # Used last time: excluded; then only the other point of label 0 is usable.
    d3 = p.decide([3.2, 0.1, 2.2, 0.0], [1, 0, 1, 2], 17, applicable=[0], excluding=[0])
    assert d3 is not None and d3.chosen == 1 and d3.outcome.tolist() == [6.0, 1.0]
    assert p.decide([3.2, 0.1, 2.2, 0.0], [1, 0, 1, 2], applicable=[1, 2]) is None


def test_update_punishes_a_hole() -> None:
    p = small_local_policy()
    q = [3.2, 0.1, 2.2, 0.0]
    f = [1, 0, 1, 2]
    d = p.decide(q, f, 17)
    assert d is not None
    w = d.neighbours["weight"]
    target = p.update(d, -50_000.0)  # terminal: the hole
    assert target == -50_000.0
    # Equation 3 from Q = C = 0, each neighbour's learning rate its kernel weight.
    assert p.q_value(17, 0) == pytest.approx(-50_000.0 * w[0])
    assert p.q_value(17, 1) == pytest.approx(-50_000.0 * w[1])
    assert p.q_value(18, 0) == 0.0  # another state is untouched
    assert p.q_entries == 2
    # Punished points look exp(-Q/beta) times farther: the other primitive wins now.
    later = p.decide(q, f, 17)
    assert later is not None and (later.label, later.chosen) == (4, 2)
    assert p.update(later, 100.0, 5.0) == pytest.approx(100.0 + 0.1 * 5.0)
    v = p.expected_value(later)
    assert p.update(later, 100.0, later) == pytest.approx(100.0 + 0.1 * v)
    with pytest.raises(mm.PolicyError, match="reward"):
        p.update(later, float("nan"))
    with pytest.raises(TypeError, match="next"):
        p.update(later, 1.0, "later")  # type: ignore[arg-type]


def test_decide_many_matches_single_decisions() -> None:
    rng = np.random.default_rng(1)
    n = 200
    x = rng.normal(size=(n, 6)) * [10, 10, 3, 3, 5, 5]
    labels = rng.integers(0, 5, size=n).astype(np.uint8)
    outcomes = rng.normal(size=(n, 2))
    p = mm.Policy.paper_global(x, labels, outcomes)
    queries = rng.normal(size=(50, 6)) * [10, 10, 3, 3, 5, 5]
    states = np.arange(50, dtype=np.uint64)
    got_labels, got_outcomes = p.decide_many(queries, states=states)
    assert got_labels.shape == (50,) and got_labels.dtype == np.int16
    assert got_outcomes.shape == (50, 2) and got_outcomes.dtype == np.float64
    for i in range(50):
        d = p.decide(queries[i], None, int(states[i]))
        assert d is not None
        assert got_labels[i] == d.label
        np.testing.assert_array_equal(got_outcomes[i], d.outcome)
    # A zero-column array of 2^40 rows costs numpy nothing; it must be refused before anything
    # is sized by its rows.
    with pytest.raises(ValueError, match="takes 6 continuous and 0 feature columns, got 0 and 0"):
        p.decide_many(np.empty((2**40, 0)))
    # Column-major and strided queries read row by row like C-ordered ones.
    for layout in (np.asfortranarray(queries), np.repeat(queries, 2, axis=1)[:, ::2]):
        again_labels, again_outcomes = p.decide_many(layout, states=states)
        np.testing.assert_array_equal(again_labels, got_labels)
        np.testing.assert_array_equal(again_outcomes, got_outcomes)


def test_save_and_load(tmp_path: Path) -> None:
    p = small_local_policy(delta=5.0)
    d = p.decide([3.2, 0.1, 2.2, 0.0], [1, 0, 1, 2], 17)
    assert d is not None
    p.update(d, -1000.0)
    f = tmp_path / "policy.mbp"
    p.save(f)
    back = mm.Policy.load(f)
    assert back.params["delta"] == 5.0
    assert back.q_value(17, 0) == p.q_value(17, 0) != 0.0
    f.write_bytes(b"not a policy file at all")
    with pytest.raises(mm.PolicyError, match="not an mbpolicy file"):
        mm.Policy.load(f)
    with pytest.raises(FileNotFoundError):
        mm.Policy.load(tmp_path / "missing.mbp")


def test_bad_inputs_name_the_fault() -> None:
    p = small_local_policy()
    with pytest.raises(mm.PolicyError, match="`continuous` has length 3, expected 4"):
        p.decide([1.0, 2.0, 3.0], [1, 0, 1, 2])
    with pytest.raises(ValueError, match="not finite"):
        p.decide([1.0, 2.0, float("inf"), 0.0], [1, 0, 1, 2])
    with pytest.raises(TypeError, match="continuous"):
        p.decide("fast", [1, 0, 1, 2])  # type: ignore[arg-type]
    with pytest.raises(mm.PolicyError, match="delta"):
        small_local_policy(delta=-1.0)
    with pytest.raises(mm.PolicyError, match="labels has 2 rows"):
        mm.Policy.paper_global(np.zeros((3, 6)), np.zeros(2, dtype=np.uint8), np.zeros((3, 1)))
    with pytest.raises(mm.PolicyError, match="data point 0"):
        mm.Policy.paper_global(np.full((1, 6), np.nan), np.zeros(1, dtype=np.uint8), np.zeros((1, 1)))
    with pytest.raises(mm.PolicyError, match="weights"):
        mm.Policy(np.zeros((1, 2)), np.zeros(1, dtype=np.uint8), np.zeros((1, 1)), weights=[1.0, -1.0])


def test_grid_discretiser() -> None:
    g = mm.GridDiscretiser([(0.0, 10.0, 10), (0.0, 1.0, 2)])
    assert g.cells([3.5, 0.7]) == [3, 1]
    assert g.key([3.5, 0.7]) == 3 + 1 * 10
    assert g.key([3.5, 0.2]) != g.key([3.5, 0.7])
    with pytest.raises(mm.PolicyError, match="axes"):
        mm.GridDiscretiser([(1.0, 0.0, 3)])
    with pytest.raises(mm.PolicyError, match="`state` has length 1"):
        g.key([1.0])


def unaligned(a: np.ndarray) -> np.ndarray:
    """The same float64 values in a buffer one byte off alignment (as a packed record's field)."""
    raw = np.zeros(a.nbytes + 1, dtype=np.uint8)
    view = np.frombuffer(raw.data, dtype=np.float64, count=a.size, offset=1).reshape(a.shape)
    view[...] = a
    assert not view.flags["ALIGNED"]
    return view


def test_unaligned_arrays_read_as_their_aligned_copies() -> None:
    rng = np.random.default_rng(3)
    x, y = rng.normal(size=(20, 6)), rng.normal(size=(20, 2))
    labels = rng.integers(0, 3, size=20).astype(np.uint8)
    a = mm.Policy.paper_global(x, labels, y)
    b = mm.Policy.paper_global(unaligned(x), labels, unaligned(y))
    q = rng.normal(size=(5, 6))
    la, oa = a.decide_many(q)
    lb, ob = b.decide_many(unaligned(q))
    np.testing.assert_array_equal(la, lb)
    np.testing.assert_array_equal(oa, ob)
    assert a.decide(unaligned(q[0])) is not None
    table = mm.DistanceTable(mm.Maze.builtin("A"))
    pts = np.array([[0.05, 0.05], [0.1, 0.2]])
    np.testing.assert_array_equal(table.distances(unaligned(pts)), table.distances(pts))


def test_arrays_of_another_dtype_are_converted_or_named() -> None:
    rng = np.random.default_rng(4)
    x, y = rng.normal(size=(3, 6)), rng.normal(size=(3, 2))
    labels = np.array([0, 1, 4], dtype=np.uint8)
    want = mm.Policy.paper_global(x, labels, y).decide_many(x)
    # Integer labels of any integer dtype whose values fit uint8, and lossless float dtypes,
    # are the same policy.
    for other in (labels.astype(np.int64), labels.astype(np.uint16), labels.astype(np.int8)):
        got = mm.Policy.paper_global(x, other, y).decide_many(x)
        np.testing.assert_array_equal(got[0], want[0])
        np.testing.assert_array_equal(got[1], want[1])
    small = x.astype(np.float32)
    np.testing.assert_array_equal(
        mm.Policy.paper_global(small, labels, y).decide_many(small)[1],
        mm.Policy.paper_global(small.astype(np.float64), labels, y).decide_many(small.astype(np.float64))[1],
    )
    with pytest.raises(TypeError, match="labels: expected a uint8 array, got float64"):
        mm.Policy.paper_global(x, labels.astype(np.float64), y)
    with pytest.raises(ValueError, match="labels: values must fit uint8 .* got 300"):
        mm.Policy.paper_global(x, np.array([0, 1, 300]), y)
    with pytest.raises(ValueError, match="labels: values must fit uint8 .* got -1"):
        mm.Policy.paper_global(x, np.array([0, -1, 3]), y)
    with pytest.raises(TypeError, match="labels: expected a 1-D array, got 2-D"):
        mm.Policy.paper_global(x, labels[:, None], y)
    with pytest.raises(TypeError, match="labels: expected a numpy array of uint8, got list"):
        mm.Policy.paper_global(x, [0, 1, 4], y)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="continuous: expected a float64 array, got complex128"):
        mm.Policy.paper_global(x.astype(np.complex128), labels, y)
    with pytest.raises(TypeError, match="outcomes: expected a float64 array, got <U1"):
        mm.Policy.paper_global(x, labels, np.full((3, 2), "a"))
    local_x = rng.normal(size=(3, 4))
    features = np.array([[1, 0, 1, 2], [1, 0, 1, 2], [3, 3, 1, 1]])
    local = mm.Policy.paper_local(local_x, features, labels, y)  # int64 features fit uint8
    with pytest.raises(TypeError, match="features: expected a uint8 array, got float64"):
        mm.Policy.paper_local(local_x, features.astype(np.float64), labels, y)
    with pytest.raises(TypeError, match="features: expected a uint8 array, got float64"):
        mm.Policy(local_x, labels, y, weights=[1.0] * 4, features=features.astype(np.float64))
    with pytest.raises(TypeError, match="labels: expected a uint8 array, got float32"):
        mm.Policy(local_x, labels.astype(np.float32), y, weights=[1.0] * 4)
    # decide_many: states of any non-negative integer dtype, features as above.
    labels_many, _ = local.decide_many(local_x, features, states=np.arange(3))
    np.testing.assert_array_equal(labels_many, local.decide_many(local_x, features.astype(np.uint8))[0])
    with pytest.raises(TypeError, match="states: expected a uint64 array, got float64"):
        local.decide_many(local_x, features, states=np.zeros(3))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="states: values must fit uint64 .* got -2"):
        local.decide_many(local_x, features, states=np.array([0, -2, 1]))
    with pytest.raises(TypeError, match="features: expected a uint8 array, got float64"):
        local.decide_many(local_x, features.astype(np.float64))
    with pytest.raises(TypeError, match="continuous: expected a float64 array, got object"):
        local.decide_many(np.zeros((3, 4), dtype=object))
