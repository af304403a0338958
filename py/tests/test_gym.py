"""The Gymnasium environment: API conformance (env checker), spaces, rewards and episodes."""

import math

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import marblemaze as mm
from marblemaze.gym import ENV_ID, MarbleMazeEnv, Rewards


def test_registered_env_passes_the_env_checker() -> None:
    env = gymnasium.make(ENV_ID)
    check_env(env.unwrapped)
    env.close()


def test_spaces() -> None:
    env = MarbleMazeEnv("tutorial")
    tilt = math.radians(10.0)
    assert env.action_space.shape == (2,)
    np.testing.assert_allclose(env.action_space.high, [tilt, tilt], rtol=1e-6)
    np.testing.assert_allclose(env.action_space.low, [-tilt, -tilt], rtol=1e-6)
    assert env.observation_space.shape == (6,) and env.observation_space.dtype == np.float64
    obs, info = env.reset(seed=5)
    assert obs.shape == (6,) and obs.dtype == np.float64
    assert obs[:2] == pytest.approx(mm.Maze.builtin("tutorial").start, abs=0.003)
    assert info["true_state"].shape == (9,)
    assert info["failures"] == 0


def test_rewards_follow_progress_and_time() -> None:
    env = MarbleMazeEnv("tutorial")
    env.reset(seed=0)
    toward = sum(env.step(np.array([0.1, 0.0], dtype=np.float32))[1] for _ in range(30))
    assert toward > 0  # the path runs +x from the start: progress pays more than time costs
    env.reset(seed=0)
    away = [env.step(np.array([-0.1, 0.0], dtype=np.float32))[1] for _ in range(30)]
    assert sum(away) < 0
    # Pinned against the left border: no progress, only the clock at -1000 per second.
    assert away[-1] == pytest.approx(Rewards.per_second * env.sim.control_dt, abs=1.0)


def test_a_hole_costs_exactly_the_agents_hole_reward() -> None:
    env = MarbleMazeEnv("tutorial")
    env.reset(seed=0)
    env.sim.place_marble(0.118, 0.100)  # hole 0 is at (0.140, 0.100)
    rewards, infos = [], []
    for _ in range(120):
        _, r, terminated, truncated, info = env.step(np.array([0.1, 0.0], dtype=np.float32))
        rewards.append(r)
        infos.append(info)
        if info["events"]:
            break
    assert infos[-1]["events"][0]["event"] == "fell_in_hole"
    assert not terminated and not truncated
    # The agent's reward of a hole performance: the hole, and neither the 10 s penalty nor
    # the re-placement a few cm ahead nor the step's own progress.
    event = infos[-1]["events"][0]
    jump = env.table.distance(*event["at"]) - env.table.distance(*event["replaced_at"])
    assert mm.m_to_cm(jump) > 2.0
    assert infos[-1]["clock"] - infos[-2]["clock"] > 10.0
    assert rewards[-1] == Rewards.hole == -50_000.0
    # The steps after it pay progress and time again.
    _, after, *_ = env.step(np.array([0.1, 0.0], dtype=np.float32))
    assert abs(after) < 1000.0


def test_a_stall_costs_the_agents_stall_charge_whatever_the_penalty() -> None:
    # A 2 s penalty after 0.5 s without progress: the agent still charges its flat -10 000.
    env = MarbleMazeEnv("tutorial", config={"rules": {"penalty": 2.0, "stall_time": 0.5}})
    _, info = env.reset(seed=0)
    for _ in range(120):
        before = info
        _, r, terminated, truncated, info = env.step(np.array([-0.1, 0.0], dtype=np.float32))
        if info["events"]:
            break
    event = info["events"][0]
    assert event["event"] == "no_progress" and not terminated and not truncated
    assert info["clock"] - before["clock"] == pytest.approx(2.0 + env.sim.control_dt)
    # The marble's own progress to where it stood, this step's time, and the stall charge.
    own = before["distance_to_goal"] - env.table.distance(*event["at"])
    want = Rewards.per_cm_progress * mm.m_to_cm(own) + Rewards.per_second * env.sim.control_dt
    assert r == pytest.approx(want + Rewards.no_progress)
    assert Rewards.no_progress == -10_000.0


def test_render_rgb_array() -> None:
    env = MarbleMazeEnv("A", render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    assert img is not None
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    assert img.std() > 10  # walls, holes and marble on a light board: not a blank image
    with pytest.raises(ValueError, match="render_mode"):
        MarbleMazeEnv("A", render_mode="human")


def test_make_with_another_maze() -> None:
    env = gymnasium.make(ENV_ID, maze="B")
    assert env.unwrapped.maze.name == "B"  # type: ignore[attr-defined]
    env.close()
