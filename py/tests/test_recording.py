"""Teacher games recorded to MCAP and read back: through Rust, and channel by channel with mcap."""

import io
import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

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
    # Nor one a float64 holds only rounded (2**60 + 1 becomes 2**60).
    rounded = to_structured([{"x": 1.5}, {"x": 2**60 + 1}], times)
    assert rounded.dtype["x"] == object and rounded["x"].tolist() == [1.5, 2**60 + 1]
    exact = to_structured([{"x": 1.5}, {"x": 2**53}], times)
    assert exact.dtype["x"] == np.float64 and exact["x"].tolist() == [1.5, 2.0**53]


def messages_unchecked(data: bytes) -> list[tuple[str, bytes]]:
    """Every message of an MCAP file read without CRC checks (mcap's default)."""
    reader = make_reader(io.BytesIO(data))
    return [(c.topic, m.data) for _, c, m in reader.iter_messages()]


def test_truncated_and_corrupt_files_raise_value_error(recorded: tuple[dict, Path], tmp_path: Path) -> None:
    _, path = recorded
    data = path.read_bytes()
    for name, content in [("empty.mcap", b""), ("magic-only.mcap", data[:8]), ("half.mcap", data[: len(data) // 2])]:
        bad = tmp_path / name
        bad.write_bytes(content)
        with pytest.raises(ValueError, match=rf"{name}: truncated or corrupt"):
            read_channels(bad)
    # A byte flipped inside a compressed chunk that mcap's unchecked reading returns as other
    # numbers without complaint: the CRC catches it.
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    chunk = summary.chunk_indexes[len(summary.chunk_indexes) // 2]
    assert chunk.compression == "zstd"
    good = messages_unchecked(data)
    start = chunk.chunk_start_offset + chunk.chunk_length // 2
    for offset in range(start, chunk.chunk_start_offset + chunk.chunk_length):
        flipped = bytearray(data)
        flipped[offset] ^= 0xFF
        try:
            if messages_unchecked(bytes(flipped)) != good:
                break
        except Exception:  # noqa: BLE001 - a flip the decompressor notices: try the next byte
            continue
    else:
        pytest.fail("no byte of the chunk changes its messages silently")
    corrupt = tmp_path / "flipped.mcap"
    corrupt.write_bytes(bytes(flipped))
    with pytest.raises(ValueError, match=r"flipped\.mcap: truncated or corrupt"):
        read_channels(corrupt)


def test_segment_refuses_observations_that_are_not_play(recorded: tuple[dict, Path]) -> None:
    _, path = recorded
    s = mm.read_recording(path)["steps"]
    obs = np.column_stack([s[k] for k in ("observed_time", "observed_x", "observed_y", "observed_vx",
                                          "observed_vy", "observed_angle_x", "observed_angle_y")])  # fmt: skip
    cases = [
        ((40, 2), np.nan, r"column `y` row 40 is NaN, not a finite number"),
        ((7, 3), np.inf, r"column `vx` row 7 is inf, not a finite number"),
        ((9, 0), -np.inf, r"column `time` row 9 is -inf, not a finite number"),
        ((10, 1), 1e300, r"column `x` row 10 is 1e300, .*off the board"),
        ((11, 5), 20.0, r"column `angle_x` row 11 is 20.0, .*radians"),
        ((12, 4), 1e200, r"column `vy` row 12 is 1e200"),
    ]
    for (row, col), value, message in cases:
        bad = obs.copy()
        bad[row, col] = value
        with pytest.raises(ValueError, match=message):
            mm.segment("tutorial", bad)
    backwards = obs.copy()
    backwards[:, 0] = obs[::-1, 0]
    with pytest.raises(ValueError, match=r"column `time` row 1 .* not after row 0"):
        mm.segment("tutorial", backwards)
    repeated = obs.copy()
    repeated[30, 0] = repeated[29, 0]
    with pytest.raises(ValueError, match=r"column `time` row 30 .* not after row 29"):
        mm.segment("tutorial", repeated)
    # Other float dtypes are read as float64; what is not numbers is named.
    assert mm.segment("tutorial", obs.astype(np.float32))["primitive"]
    with pytest.raises(TypeError, match="observations: expected a float64 array, got complex128"):
        mm.segment("tutorial", obs.astype(np.complex128))


@pytest.mark.parametrize(
    "options",
    [{}, {"compression": CompressionType.NONE}, {"use_chunking": False}, {"enable_crcs": False},
     {"enable_data_crcs": True}, {"use_summary_offsets": False, "use_statistics": False}],  # fmt: skip
)
def test_files_of_other_writers_read_with_their_crcs(tmp_path: Path, options: dict[str, Any]) -> None:
    # The checks follow the format, not our writer: with or without chunks, compression and CRCs.
    path = tmp_path / "other.mcap"
    with path.open("wb") as f:
        writer = Writer(f, **options)
        writer.start()
        channel = writer.register_channel("/t", "json", 0)
        for i in range(5):
            writer.add_message(channel, i * 10**9, json.dumps({"i": i}).encode(), i * 10**9)
        writer.finish()
    assert read_channels(path)["/t"]["i"].tolist() == [0, 1, 2, 3, 4]
    if options.get("enable_data_crcs"):
        # With every section's CRC written (as ours are), no byte changes unseen.
        good = path.read_bytes()
        for offset in range(0, len(good), 7):
            data = bytearray(good)
            data[offset] ^= 0xFF
            path.write_bytes(bytes(data))
            with pytest.raises(ValueError, match="other.mcap: truncated or corrupt"):
                read_channels(path)


def test_a_recording_that_cannot_be_written_is_an_os_error(tmp_path: Path) -> None:
    # A directory where the file should go, and a directory that does not exist: the OS's own
    # error classes, naming the path, and nothing left behind.
    with pytest.raises(OSError, match="is a directory"):
        mm.play_teacher("tutorial", seed=1, record=tmp_path)
    missing = tmp_path / "missing" / "g.mcap"
    with pytest.raises(FileNotFoundError, match="missing"):
        mm.play_teacher("tutorial", seed=1, record=missing)
    assert list(tmp_path.iterdir()) == []
