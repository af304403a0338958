"""Teacher games recorded to MCAP and read back: through Rust, and channel by channel with mcap."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import marblemaze as mm
from marblemaze.recording import flatten, read_channels, to_structured


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, Path]:
    path = tmp_path_factory.mktemp("rec") / "teacher.mcap"
    game = mm.play_teacher("tutorial", seed=3, record=path)
    return game, path


def test_teacher_game(recorded: tuple[dict, Path]) -> None:
    game, _ = recorded
    assert game["maze"] == "tutorial" and game["seed"] == 3
    r = game["result"]
    assert isinstance(r, mm.GameResult)
    assert r.reached_goal
    perf = pd.DataFrame(game["performances"])
    assert len(perf) > 0
    assert set(perf["primitive"]) <= {"Roll To Corner", "Roll Off Wall", "Roll From Wall", "Guide", "Corner"}
    assert (perf["end_time"] >= perf["start_time"]).all()
    assert perf["end_time"].is_monotonic_increasing
    # The performances' progress adds up to the path from start to goal (less re-placements).
    assert perf["progress"].sum() == pytest.approx(r.path_length_m, abs=0.05)
    again = mm.play_teacher("tutorial", seed=3)
    np.testing.assert_array_equal(again["result"].trajectory["true_x"], r.trajectory["true_x"])


def test_recording_reads_back_equal_to_the_game(recorded: tuple[dict, Path]) -> None:
    game, path = recorded
    rec = mm.read_recording(path)
    assert rec["player"] == "teacher" and rec["seed"] == 3
    assert rec["maze"] == mm.Maze.builtin("tutorial")
    traj = game["result"].trajectory
    steps = rec["steps"]
    assert len(steps["time"]) == len(traj["time"]) > 100
    for ours, theirs in [
        ("time", "time"),
        ("true_x", "true_x"),
        ("true_y", "true_y"),
        ("observed_x", "observed_x"),
        ("angle_x", "angle_x"),
        ("command_y", "command_y"),
    ]:
        np.testing.assert_array_equal(steps[ours], traj[theirs], err_msg=ours)
    for k, v in game["performances"].items():
        if isinstance(v, np.ndarray):
            np.testing.assert_array_equal(rec["performed"][k], v, err_msg=k)
        else:
            assert rec["performed"][k] == v
    assert [e["event"] for e in rec["events"]] == [e["event"] for e in game["events"]]
    assert rec["result"] is not None and rec["result"].time_s == game["result"].time_s


def test_channels_as_structured_arrays(recorded: tuple[dict, Path]) -> None:
    game, path = recorded
    channels = read_channels(path)
    assert {"/game/info", "/game/step", "/game/result"} <= set(channels)
    step = channels["/game/step"]
    assert step.dtype.names is not None
    assert step.dtype["log_time"] == np.float64 and step.dtype["truth.position.x"] == np.float64
    traj = game["result"].trajectory
    assert len(step) == len(traj["time"])
    np.testing.assert_array_equal(step["truth.position.x"], traj["true_x"])
    np.testing.assert_array_equal(step["observed.position.y"], traj["observed_y"])
    np.testing.assert_allclose(step["log_time"], traj["time"], atol=1e-9)
    assert np.all(np.diff(step["step"]) == 1) and step.dtype["step"] == np.int64
    info = channels["/game/info"]
    assert len(info) == 1 and info["player"][0] == "teacher"
    only = read_channels(path, topics=["/game/result"])
    assert list(only) == ["/game/result"]
    assert bool(only["/game/result"]["reached_goal"][0])


def test_flatten_and_missing_fields() -> None:
    assert flatten({"a": {"b": 1, "c": {"d": 2.5}}, "e": [1, 2]}) == {"a.b": 1, "a.c.d": 2.5, "e": [1, 2]}
    arr = to_structured([{"x": 1.0, "n": 2, "ok": True}, {"x": 2, "s": "hi"}], [(0.0, 0.0), (1.0, 1.0)])
    assert arr.dtype["x"] == np.float64 and arr["x"].tolist() == [1.0, 2.0]
    assert arr["n"].tolist() == [2, -1]
    assert arr["ok"].tolist() == [True, False]
    assert arr["s"].tolist() == [None, "hi"]


def test_bad_recordings(tmp_path: Path) -> None:
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"this is not an mcap file")
    with pytest.raises(ValueError, match="bad.mcap"):
        mm.read_recording(bad)
    with pytest.raises(FileNotFoundError):
        mm.read_recording(tmp_path / "missing.mcap")


def test_segmenting_the_recorded_observations(recorded: tuple[dict, Path]) -> None:
    game, path = recorded
    s = mm.read_recording(path)["steps"]
    obs = np.column_stack([s[k] for k in ("observed_time", "observed_x", "observed_y", "observed_vx",
                                          "observed_vy", "observed_angle_x", "observed_angle_y")])  # fmt: skip
    seg = pd.DataFrame(mm.segment("tutorial", obs))
    assert len(seg) > 0
    assert set(seg["primitive"]) <= {"Roll To Corner", "Roll Off Wall", "Roll From Wall", "Guide", "Corner"}
    assert seg["start_time"].is_monotonic_increasing
    assert (seg["end_time"] >= seg["start_time"]).all()
    assert seg["end_time"].max() <= s["time"][-1] + 1e-9
    assert seg["progress"].sum() > 0.5 * game["result"].path_length_m
    with pytest.raises(ValueError, match=r"shape \(n, 7\)"):
        mm.segment("tutorial", obs[:, :6])


def test_a_seed_beyond_int64_reads_back_exactly(tmp_path: Path) -> None:
    # Game seeds are 64-bit hashes: half of them do not fit an int64.
    path = tmp_path / "big-seed.mcap"
    mm.play_teacher("tutorial", seed=2**64 - 1, record=path)
    info = read_channels(path, topics=["/game/info"])["/game/info"]
    assert info.dtype["seed"] == np.uint64
    assert int(info["seed"][0]) == 2**64 - 1


def test_integers_keep_their_exact_values() -> None:
    times = [(0.0, 0.0), (1.0, 1.0)]
    unsigned = to_structured([{"n": 2**63}, {"n": 1}], times)
    assert unsigned.dtype["n"] == np.uint64 and unsigned["n"].tolist() == [2**63, 1]
    # Neither int64 nor uint64 holds both, nor a missing value of a uint64 column: objects.
    for rows, values in [
        ([{"n": -1}, {"n": 2**63}], [-1, 2**63]),
        ([{"n": 2**64}, {"n": 0}], [2**64, 0]),
        ([{"n": -(2**63) - 1}, {"n": 0}], [-(2**63) - 1, 0]),
        ([{"n": 2**63}, {}], [2**63, None]),
    ]:
        arr = to_structured(rows, times)
        assert arr.dtype["n"] == object and arr["n"].tolist() == values
    # A number no float64 holds stays exact too.
    mixed = to_structured([{"x": 1.5}, {"x": 10**400}], times)
    assert mixed.dtype["x"] == object and mixed["x"].tolist() == [1.5, 10**400]
