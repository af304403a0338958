"""The simulator seen from Python: physics, arrays, events, results, configuration and errors."""

import math

import numpy as np
import pandas as pd
import pytest

import marblemaze as mm

ROLLING = 5.0 / 7.0


def frictionless_tutorial(seed: int = 0) -> mm.Simulator:
    return mm.Simulator("tutorial", config={"marble": {"rolling_resistance": 0.0}}, seed=seed)


@pytest.mark.parametrize("tilt_deg", [2.0, 5.0, 8.0])
def test_rolling_sphere_acceleration_on_a_tilted_board(tilt_deg: float) -> None:
    """A solid sphere rolling down a slope accelerates at 5/7 g sin(theta), not g sin(theta)."""
    sim = frictionless_tutorial()
    theta = math.radians(tilt_deg)
    sim.place_marble(0.030, 0.090)  # top lane, open to the right
    sim.set_board_angles(theta, 0.0)
    t0, x0 = sim.true_state()[0], sim.true_state()[1]
    states = [sim.step((theta, 0.0))[1] for _ in range(18)]  # 0.3 s
    assert not sim.touching_wall
    t = np.array([s[0] for s in states]) - t0
    x = np.array([s[1] for s in states]) - x0
    vx = np.array([s[3] for s in states])
    expected = ROLLING * mm.G * math.sin(theta)
    a_from_v = np.polyfit(t, vx, 1)[0]
    assert a_from_v == pytest.approx(expected, rel=0.01)
    assert a_from_v < 0.8 * mm.G * math.sin(theta)  # clearly not a sliding block
    assert x[-1] == pytest.approx(0.5 * expected * t[-1] ** 2, rel=0.03)
    assert np.abs([s[4] for s in states]).max() < 1e-6  # no motion across the slope


def test_rolling_resistance_slows_the_marble() -> None:
    sim = mm.Simulator("tutorial")
    resist = sim.config["marble"]["rolling_resistance"]
    assert resist > 0
    sim.place_marble(0.030, 0.090, vx=0.05)
    _, true0, _ = sim.step((0.0, 0.0))
    sim.run_steps((0.0, 0.0), 30)
    true1 = sim.true_state()
    decel = (true0[3] - true1[3]) / (true1[0] - true0[0])
    assert decel == pytest.approx(resist, rel=0.05)


def test_step_arrays_and_reset_determinism() -> None:
    sim = mm.Simulator("A", seed=3)
    obs0 = sim.reset(seed=3)
    assert obs0.shape == (len(mm.OBSERVATION_FIELDS),) == (7,) and obs0.dtype == np.float64
    assert obs0[0] == 0.0 and obs0[1:3] == pytest.approx(sim.maze.start, abs=0.003)
    actions = [np.array([0.02, -0.05]), (0.0, -0.1), [0.05, 0.0], np.array([0.03, 0.01], dtype=np.float32)]
    run1 = [sim.step(a) for a in actions * 10]
    sim.reset(seed=3)
    run2 = [sim.step(a) for a in actions * 10]
    for (o1, s1, e1), (o2, s2, e2) in zip(run1, run2, strict=True):
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(s1, s2)
        assert e1 == e2
    obs, true, events = run1[-1]
    assert true.shape == (len(mm.TRUE_STATE_FIELDS),) == (9,)
    assert true[0] == pytest.approx(40 * sim.control_dt) == obs[0]
    assert true[7:9] == pytest.approx([0.03, 0.01], abs=1e-7)  # the last command
    assert events == []
    sim.reset(seed=4)
    other = [sim.step(a)[0] for a in actions * 10]
    assert not np.array_equal(other[-1], run1[-1][0])  # another seed, other sensor noise


def test_commands_are_clamped_and_nan_is_level() -> None:
    sim = mm.Simulator("A")
    assert sim.max_tilt == pytest.approx(math.radians(10.0))
    _, true, _ = sim.step((1.0, -1.0))
    assert true[7:9] == pytest.approx([sim.max_tilt, -sim.max_tilt])
    _, true, _ = sim.step((math.nan, 0.05))
    assert true[7:9] == pytest.approx([0.0, 0.05])


def test_falling_in_a_hole_is_an_event_and_a_failure() -> None:
    sim = mm.Simulator("tutorial")
    sim.place_marble(0.115, 0.100)  # hole 0 is at (0.140, 0.100)
    n, events = sim.run_steps((0.1, 0.0), 120)
    holes = [e for e in events if e["event"] == "fell_in_hole"]
    assert holes, events
    e = holes[0]
    assert e["hole"] == 0
    assert math.dist(e["at"], (0.140, 0.100)) == pytest.approx(0.0075, abs=0.002)
    assert sim.maze.is_free(*e["replaced_at"])
    assert sim.failures >= 1
    assert sim.clock == pytest.approx(sim.time + 10.0 * sim.failures)
    assert n == 120


def test_result_and_trajectory_as_dataframe() -> None:
    sim = mm.Simulator("A", seed=1)
    for _ in range(50):
        sim.step((0.0, -0.08))
    r = sim.result()
    assert not r.reached_goal
    assert r.failures == 0
    assert r.time_s == pytest.approx(50 * sim.control_dt)
    assert r.path_length_m == pytest.approx(sim.maze.path_length)
    assert r.avg_velocity_cm_s == pytest.approx(100 * r.avg_velocity_m_s)
    assert r.avg_velocity_m_s > 0
    df = pd.DataFrame(r.trajectory)
    assert list(df.columns) == [
        "time", "true_x", "true_y", "observed_x", "observed_y", "vx", "vy",
        "angle_x", "angle_y", "command_x", "command_y",
    ]  # fmt: skip
    assert len(df) == 50 and (df.dtypes == np.float64).all()
    assert df["true_y"].iloc[-1] < df["true_y"].iloc[0]  # rolled toward -y
    assert (df["observed_x"] - df["true_x"]).abs().max() < 0.005
    summary = pd.DataFrame([r.summary()])
    assert summary.loc[0, "failures"] == 0
    sim.set_recording(False)
    sim.step((0.0, 0.0))
    assert len(sim.result().trajectory["time"]) == 50


def test_configuration_dict_and_its_errors() -> None:
    sim = mm.Simulator(mm.Maze.builtin("B"), config={"control_hz": 30.0, "physics_hz": 240.0})
    assert sim.control_dt == pytest.approx(1 / 30)
    assert sim.physics_dt == pytest.approx(1 / 240)
    assert sim.config["rules"]["penalty"] == 10.0
    with pytest.raises(mm.SimConfigError, match=r"unknown field `marble\.radiu`"):
        mm.Simulator("A", config={"marble": {"radiu": 0.006}})
    with pytest.raises(ValueError, match="field `physics_hz`"):
        mm.Simulator("A", config={"physics_hz": 100.0})
    # Rates and times that would make one step, or one game, run without bound.
    with pytest.raises(ValueError, match="field `physics_hz`"):
        mm.Simulator("A", config={"physics_hz": 6e13})
    with pytest.raises(ValueError, match=r"field `rules\.max_game_time`"):
        mm.Simulator("A", config={"rules": {"max_game_time": 1e300}})
    with pytest.raises(ValueError, match=r"field `rules\.stall_time`"):
        mm.Simulator("A", config={"rules": {"stall_time": 1e-9}})
    with pytest.raises(ValueError, match="simulator configuration"):
        mm.Simulator("A", config={"control_hz": "fast"})
    with pytest.raises(ValueError, match="field `marble` is a table"):
        mm.Simulator("A", config={"marble": 3})
    with pytest.raises(ValueError, match=r"field `rules\.penalty` is inf"):
        mm.Simulator("A", config={"rules": {"penalty": math.inf}})
    # numpy numbers are the numbers they are.
    assert mm.Simulator("A", config={"control_hz": np.float64(30.0)}).control_dt == pytest.approx(1 / 30)
    # A dict that contains itself is an error, not a stack overflow that aborts the interpreter.
    looped: dict[str, object] = {}
    looped["rules"] = looped
    with pytest.raises(ValueError, match=r"`rules(\.rules)*` nests more than 32 levels deep"):
        mm.Simulator("A", config=looped)
    with pytest.raises(ValueError, match="nests more than 32 levels deep"):
        mm.Agent("A", "LG", teacher_games=1, seed=1, config={"q_grid": [looped]})


def test_bad_maze_and_action_arguments() -> None:
    with pytest.raises(FileNotFoundError, match="nowhere: cannot read the maze file"):
        mm.Simulator("nowhere")  # neither a built-in name nor a file
    with pytest.raises(TypeError, match="expected a Maze"):
        mm.Simulator(42)  # type: ignore[arg-type]
    sim = mm.Simulator()
    assert sim.maze.name == "A"
    with pytest.raises(ValueError, match="expected two board angles"):
        sim.step((0.1, 0.2, 0.3))
    with pytest.raises(ValueError, match="expected two board angles"):
        sim.step(np.zeros(3))
    with pytest.raises(ValueError, match="expected two board angles"):
        sim.step("up")


@pytest.mark.parametrize(
    ("args", "argument"),
    [
        ((math.nan, 0.09), "position"),
        ((0.03, math.inf), "position"),
        ((0.03, 0.09, math.nan, 0.0), "velocity"),
        ((0.03, 0.09, 0.0, -math.inf), "velocity"),
    ],
)
def test_place_marble_refuses_non_finite_values(args: tuple[float, ...], argument: str) -> None:
    sim = mm.Simulator("tutorial")
    sim.place_marble(0.030, 0.090)
    with pytest.raises(ValueError, match=f"argument `{argument}` must be finite"):
        sim.place_marble(*args)
    assert sim.true_state()[1:5].tolist() == [0.030, 0.090, 0.0, 0.0]
    sim.step((0.02, 0.0))
    assert np.isfinite(sim.true_state()).all()


def test_an_unaligned_action_steps_as_its_values() -> None:
    raw = np.zeros(17, dtype=np.uint8)
    action = np.frombuffer(raw.data, dtype=np.float64, count=2, offset=1)
    action[...] = [0.02, -0.01]
    assert not action.flags["ALIGNED"]
    a, b = mm.Simulator("A", seed=3), mm.Simulator("A", seed=3)
    a.reset(seed=3)
    b.reset(seed=3)
    for _ in range(5):
        np.testing.assert_array_equal(a.step(action)[0], b.step(np.array([0.02, -0.01]))[0])
