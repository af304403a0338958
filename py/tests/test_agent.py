"""The learning agent from Python: built from observed teacher games, one game per call, its
decisions, its rewards, practice, save and load."""

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

import marblemaze as mm

PRIMITIVES = {"Roll To Corner", "Roll Off Wall", "Roll From Wall", "Guide", "Corner"}
END_REASONS = {"subgoal", "hole", "out of bounds", "timeout", "goal", "no progress", "game over"}
TRACE_FLOATS = [
    "start_time",
    "end_time",
    "reward",
    "progress",
    "start_x",
    "start_y",
    "start_vx",
    "start_vy",
    "end_x",
    "end_y",
    "end_vx",
    "end_vy",
    "subgoal_x",
    "subgoal_y",
    "subgoal_vx",
    "subgoal_vy",
    "subgoal_angle_x",
    "subgoal_angle_y",
]


@pytest.fixture(scope="module")
def lg(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An LG agent that observed 3 teacher games on board A, saved so each test gets a fresh copy."""
    agent = mm.Agent("A", "LG", teacher_games=3, seed=2)
    path = tmp_path_factory.mktemp("agent") / "lg.agent"
    agent.save(path)
    return path


def same_game(a: dict[str, Any], b: dict[str, Any]) -> None:
    for k in ["seed", "practice", "time_s", "failures", "reached_goal", "avg_velocity_cm_s", "q_entries"]:
        assert a[k] == b[k], k
    pd.testing.assert_frame_equal(pd.DataFrame(a["decisions"]), pd.DataFrame(b["decisions"]))


def test_an_lg_agent_observing_three_teacher_games_plays_a_game_on_a_that_ends(lg: Path) -> None:
    agent = mm.Agent.load(lg)
    assert agent.condition == "LG"
    assert agent.database_size > 20
    assert agent.q_entries == 0
    game = agent.play_game("A")
    assert game["maze"] == agent.maze.name
    assert game["time_s"] > 0.0
    result = game["result"]
    assert result.reached_goal == game["reached_goal"]
    assert result.time_s == game["time_s"] and result.failures == game["failures"]
    limit = mm.Simulator("A").config["rules"]["max_game_time"]
    assert game["reached_goal"] or result.time_s >= limit
    assert len(game["decisions"]["primitive"]) > 0
    assert agent.games_played == 1


def test_the_decision_trace_has_consistent_shapes_dtypes_and_rewards(lg: Path) -> None:
    agent = mm.Agent.load(lg)
    d = agent.play_game("A", seed=4)["decisions"]
    n = len(d["primitive"])
    assert n > 3
    for k in TRACE_FLOATS:
        assert d[k].shape == (n,) and d[k].dtype == np.float64, k
    assert d["primitive_code"].dtype == np.uint8 and d["chosen"].dtype == np.uint32
    assert d["relaxed"].dtype == np.bool_ and d["corner_locked"].dtype == np.bool_
    assert len(d["end_reason"]) == n and set(d["end_reason"]) <= END_REASONS
    assert set(d["primitive"]) <= PRIMITIVES
    assert (d["chosen"] < agent.database_size).all()
    assert (np.diff(d["start_time"]) > 0).all() and (d["end_time"] >= d["start_time"]).all()
    # The rule: no data point twice in a row (unless the rules had to be relaxed).
    repeats = (d["chosen"][1:] == d["chosen"][:-1]) & ~d["relaxed"][1:]
    assert not repeats.any()
    # The paper's rewards: +500 per cm of progress, -1000 per second, a hole -50 000, the goal +10 000,
    # a stall its 10 s penalty at -1000 per second.
    for i in range(n):
        if d["end_reason"][i] == "hole":
            expected = -50_000.0
        else:
            expected = 500.0 * d["progress"][i] * 100.0 - 1000.0 * (d["end_time"][i] - d["start_time"][i])
            expected += 10_000.0 if d["end_reason"][i] == "goal" else 0.0
            expected -= 10_000.0 if d["end_reason"][i] == "no progress" else 0.0
        assert d["reward"][i] == pytest.approx(expected, abs=1e-6), i
    assert len(pd.DataFrame(d)) == n


def test_practice_changes_q_and_observation_only_does_not(lg: Path) -> None:
    agent = mm.Agent.load(lg)
    agent.play_game("A", practice=False)
    assert agent.q_entries == 0
    game = agent.play_game("A", practice=True)
    assert agent.q_entries > 0 and game["q_entries"] == agent.q_entries
    # A second practice game meets Q states the first did not, and learns there.
    before = agent.q_entries
    agent.play_game("A", practice=True)
    assert agent.q_entries > before


def test_same_seed_same_game_and_fresh_agents_play_the_same_games(lg: Path) -> None:
    a, b = mm.Agent.load(lg, seed=7), mm.Agent.load(lg, seed=7)
    same_game(a.play_game("A", True), b.play_game("A", True))
    same_game(a.play_game("A", True), b.play_game("A", True))
    c = mm.Agent.load(lg, seed=7)
    first = c.play_game("A", seed=123)
    second = c.play_game("A", seed=124)
    # Another seed, another game (the sensor's noise alone moves every decision's start).
    assert list(first["decisions"]["start_x"]) != list(second["decisions"]["start_x"])
    d = mm.Agent.load(lg, seed=7)
    same_game(first, d.play_game("A", seed=123))


def test_rewards_are_readable_and_settable_and_used(lg: Path) -> None:
    agent = mm.Agent.load(lg)
    assert agent.rewards == {"per_cm_progress": 500.0, "per_second": -1000.0, "hole": -50_000.0, "goal": 10_000.0, "no_progress": -10_000.0}
    agent.rewards = {"per_cm_progress": 1000.0, "per_second": 0.0}
    assert agent.rewards["per_cm_progress"] == 1000.0 and agent.rewards["hole"] == -50_000.0
    assert agent.config["rewards"] == agent.rewards
    d = agent.play_game("A", seed=4)["decisions"]
    for i, reason in enumerate(d["end_reason"]):
        if reason == "hole":
            assert d["reward"][i] == -50_000.0
        else:
            bonus = {"goal": 10_000.0, "no progress": -10_000.0}.get(reason, 0.0)
            assert d["reward"][i] == pytest.approx(1000.0 * d["progress"][i] * 100.0 + bonus, abs=1e-6)
    built = mm.Agent("A", "LL", teacher_games=1, seed=3, config={"rewards": {"goal": 1.0}, "corner_release": 0.03})
    assert built.rewards["goal"] == 1.0 and built.config["corner_release"] == 0.03
    assert built.config["condition"] == "LL"
    # The configuration an agent reports is one it accepts back, numpy numbers included.
    again = mm.Agent("A", "LL", teacher_games=1, seed=3, config=built.config)
    assert again.config == built.config
    with pytest.raises(ValueError, match="condition argument LG"):
        mm.Agent("A", "LG", teacher_games=1, config=built.config)
    scalar = mm.Agent("A", "LL", teacher_games=1, seed=3, config={"corner_release": np.float32(0.03)})
    assert scalar.config["corner_release"] == pytest.approx(0.03)


def test_bad_condition_rewards_and_config_raise_value_error(lg: Path) -> None:
    with pytest.raises(ValueError, match="condition `XY`"):
        mm.Agent("A", "XY")
    agent = mm.Agent.load(lg)
    with pytest.raises(ValueError, match="reward `hole` must be a finite number"):
        agent.rewards = {"hole": math.nan}
    with pytest.raises(ValueError, match="reward `goal` must be a number"):
        agent.rewards = {"goal": "lots"}  # type: ignore[dict-item]
    with pytest.raises(ValueError, match="unknown reward `bonus`"):
        agent.rewards = {"bonus": 1.0}
    assert agent.rewards["hole"] == -50_000.0, "a refused assignment changes nothing"
    with pytest.raises(ValueError, match="per_second"):
        mm.Agent("A", "LG", teacher_games=1, config={"rewards": {"per_second": math.inf}})
    with pytest.raises(ValueError, match="unknown field `q_grid.size`"):
        mm.Agent("A", "LG", teacher_games=1, config={"q_grid": {"size": 2.0}})
    with pytest.raises(ValueError, match="beta"):
        mm.Agent("A", "LG", teacher_games=1, config={"params": {"beta": -1.0}})
    with pytest.raises(ValueError, match=r"field `params\.beta` is NaN"):
        mm.Agent("A", "LG", teacher_games=1, config={"params": {"beta": math.nan}})
    with pytest.raises(ValueError, match=r"field `corner_release`: -0.01 m must be a distance"):
        mm.Agent("A", "LG", teacher_games=1, config={"corner_release": -0.01})
    for games in (0, 10**9):
        with pytest.raises(ValueError, match=r"teacher_games \(\d+\) must be between 1 and 10000"):
            mm.Agent("A", "LG", teacher_games=games)
    with pytest.raises(ValueError, match="not both"):
        mm.Agent("A", "LG", teacher_games=1, observations=[])
    with pytest.raises(ValueError, match="no observed primitive performances"):
        mm.Agent("A", "LG", observations=[])
    with pytest.raises(ValueError, match="`Jump` is not a primitive"):
        mm.Agent("A", "LG", observations=[{"primitive": ["Jump"]}])


def test_decide_is_the_first_decision_of_the_game_and_changes_nothing(lg: Path) -> None:
    agent = mm.Agent.load(lg)
    agent.play_game("A", practice=True)
    entries = agent.q_entries
    sim = mm.Simulator("A", seed=9)
    obs = sim.reset(seed=9)
    d = agent.decide(obs, "A")
    assert d is not None
    assert d["primitive"] in PRIMITIVES and 0 <= d["chosen"] < agent.database_size
    assert d["subgoal"].shape == (6,) and d["plan_subgoal"].shape == (6,)
    assert isinstance(d["forward"], mm.Direction4) and isinstance(d["decision"], mm.Decision)
    assert d["decision"].chosen == d["chosen"]
    again = agent.decide(obs[1:], "A")
    assert again is not None and again["chosen"] == d["chosen"]
    np.testing.assert_array_equal(again["subgoal"], d["subgoal"])
    other = agent.decide(obs, last_point=d["chosen"])
    assert other is not None and other["chosen"] != d["chosen"]
    assert agent.q_entries == entries
    game = agent.play_game(sim, seed=9)
    first = game["decisions"]
    assert first["primitive"][0] == d["primitive"] and first["chosen"][0] == d["chosen"]
    assert (first["subgoal_x"][0], first["subgoal_y"][0]) == (d["plan_subgoal"][0], d["plan_subgoal"][1])
    assert len(game["result"].trajectory["time"]) > 10, "a Simulator passed in keeps its recording on"
    with pytest.raises(ValueError, match="7 numbers"):
        agent.decide(np.zeros(3))
    bad = obs.copy()
    bad[3] = np.nan
    with pytest.raises(ValueError, match="observation: vx is NaN, not a finite number"):
        agent.decide(bad)
    # A refused call leaves the agent on its maze.
    assert agent.maze.name == "A"
    with pytest.raises(ValueError, match="last_point 1000000 is not a point"):
        agent.decide(obs, "B", last_point=10**6)
    assert agent.maze.name == "A"


def test_observations_from_a_recording_and_from_segments_build_the_same_memory(tmp_path: Path) -> None:
    path = tmp_path / "teacher.mcap"
    mm.play_teacher("A", seed=5, record=path)
    rec = mm.read_recording(path)
    steps = rec["steps"]
    observed = np.column_stack(
        [steps[k] for k in ["observed_time", "observed_x", "observed_y", "observed_vx", "observed_vy",
                            "observed_angle_x", "observed_angle_y"]]
    )
    segments = mm.segment("A", observed)
    from_file = mm.Agent("A", "LG", observations=[path])
    from_dict = mm.Agent("A", "LG", observations=[segments])
    assert from_file.database_size == from_dict.database_size == len(segments["primitive"])
    obs = mm.Simulator("A", seed=1).reset(seed=1)
    a, b = from_file.decide(obs), from_dict.decide(obs)
    assert a is not None and b is not None and a["chosen"] == b["chosen"]
    mm.play_teacher("B", seed=5, record=tmp_path / "b.mcap")
    with pytest.raises(ValueError, match="maze `B`"):
        mm.Agent("A", "LG", observations=[tmp_path / "b.mcap"])
    damaged = {k: np.array(v, copy=True) for k, v in segments.items()}
    damaged["start_vx"][2] = np.nan
    with pytest.raises(ValueError, match=r"observations\[1\]: column `start_vx` row 2 is NaN"):
        mm.Agent("A", "LG", observations=[path, damaged])


def test_save_and_load_keep_the_learnt_agent(lg: Path, tmp_path: Path) -> None:
    agent = mm.Agent.load(lg)
    agent.play_game("A", practice=True, seed=1)
    path = tmp_path / "practised.agent"
    agent.save(path)
    back = mm.Agent.load(path)
    assert back.q_entries == agent.q_entries > 0 and back.config == agent.config
    same_game(agent.play_game("A", True, seed=2), back.play_game("A", True, seed=2))
    snapshot = agent.policy()
    assert len(snapshot) == agent.database_size and snapshot.q_entries == agent.q_entries
    with pytest.raises(FileNotFoundError):
        mm.Agent.load(tmp_path / "missing.agent")
    (tmp_path / "junk.agent").write_bytes(b"not an agent")
    with pytest.raises(ValueError, match="bad magic"):
        mm.Agent.load(tmp_path / "junk.agent")


def test_gg_plays_only_the_board_it_observed() -> None:
    gg = mm.Agent("A", "GG", teacher_games=1, seed=3)
    with pytest.raises(ValueError, match="GG cannot play"):
        gg.play_game("B")
    lg = mm.Agent("A", "LG", teacher_games=1, seed=3)
    game = lg.play_game("B")
    assert game["maze"] == mm.Maze.builtin("B").name and lg.maze.name == game["maze"]


def test_an_observation_in_a_strided_or_unaligned_array_decides_alike(lg: Path) -> None:
    agent = mm.Agent.load(lg)
    obs = mm.Simulator("A", seed=1).reset(seed=1)
    strided = np.zeros(2 * obs.size)
    strided[::2] = obs
    raw = np.zeros(obs.nbytes + 1, dtype=np.uint8)
    shifted = np.frombuffer(raw.data, dtype=np.float64, count=obs.size, offset=1)
    shifted[...] = obs
    assert not strided[::2].flags["C_CONTIGUOUS"] and not shifted.flags["ALIGNED"]
    expected = agent.decide(obs)
    assert expected is not None
    for view in (strided[::2], shifted):
        got = agent.decide(view)
        assert got is not None and got["chosen"] == expected["chosen"]


def rewritten(src: Path, dst: Path, step: int, change: Any) -> None:
    """`src` copied to `dst` with `change` applied to the JSON of `/game/step` message `step`."""
    with src.open("rb") as f_in, dst.open("wb") as f_out:
        reader = make_reader(f_in)
        summary = reader.get_summary()
        assert summary is not None
        writer = Writer(f_out, enable_data_crcs=True)
        header = reader.get_header()
        writer.start(header.profile, header.library)
        schemas = {i: writer.register_schema(s.name, s.encoding, s.data) for i, s in summary.schemas.items()}
        channels = {
            i: writer.register_channel(c.topic, c.message_encoding, schemas[c.schema_id], c.metadata)
            for i, c in summary.channels.items()
        }
        for _, channel, m in reader.iter_messages(log_time_order=False):
            data = m.data
            if channel.topic == "/game/step":
                message = json.loads(data)
                if message["step"] == step:
                    change(message)
                    data = json.dumps(message).encode()
            writer.add_message(channels[channel.id], m.log_time, data, m.publish_time, m.sequence)
        writer.finish()


def test_a_recording_whose_observations_are_not_play_is_named(tmp_path: Path) -> None:
    path = tmp_path / "teacher.mcap"
    mm.play_teacher("tutorial", seed=5, record=path)
    copy = tmp_path / "copy.mcap"
    rewritten(path, copy, 3, lambda m: None)
    assert mm.Agent("tutorial", "LG", observations=[copy]).database_size > 0
    lost = tmp_path / "lost.mcap"
    rewritten(path, lost, 3, lambda m: m["observed"]["position"].update(x=None))  # written as null: NaN
    assert np.isnan(mm.read_recording(lost)["steps"]["observed_x"][3])
    with pytest.raises(ValueError, match=r"observations\[0\]: .*lost\.mcap: observed steps: column `x` row 3 is NaN"):
        mm.Agent("tutorial", "LG", observations=[lost])
    back = tmp_path / "back.mcap"
    rewritten(path, back, 8, lambda m: m["observed"].update(time=0.0))
    with pytest.raises(ValueError, match=r"back\.mcap: observed steps: column `time` row 8 is 0.0, not after row 7"):
        mm.Agent("tutorial", "LG", observations=[back])
