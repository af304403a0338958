"""A Gymnasium environment of the simulated marble maze, registered as ``marblemaze/Maze-v0``.

The action is the commanded pair of board angles (angle_x, angle_y) in radians, within ±max tilt
(10° by default). The observation is what the robot sees: the sensor's filtered noisy marble
position (m), the velocity from it (m/s) and the measured board angles (rad), float64 in the order
x, y, vx, vy, angle_x, angle_y. One step is one control period (1/60 s by default).

The reward is the paper's (Section IV-A) as the learning agent (``marblemaze::agent::Rewards``)
pays it, per step: +500 per cm of progress along the printed path, -1000 per second of simulated
time and +10 000 for reaching the goal. A step in which the marble falls into a hole pays exactly
-50 000, as the agent's hole performance does: no time term (neither the step's nor the game's
10 s penalty) and no progress term. A step in which the game re-places a stalled marble pays the
marble's own progress (to where it stood, not to where it was put back), the step's time and the
agent's flat -10 000 stall charge (the paper's 10 s penalty at -1000 per second, whatever
penalty the simulator's rules add to the clock). An episode terminates at the goal and is
truncated when the game's clock, penalties included, reaches its cap (300 s by default).

    import gymnasium
    import marblemaze.gym  # registers the environment

    env = gymnasium.make("marblemaze/Maze-v0", maze="B")
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
import numpy.typing as npt
from gymnasium import spaces

from marblemaze._marblemaze import Maze, Simulator, m_to_cm

__all__ = ["ENV_ID", "MarbleMazeEnv", "Rewards"]

ENV_ID = "marblemaze/Maze-v0"

#: Bound on the observed speed per axis, m/s: well above anything a 10° board gives a marble
#: between walls (observations are clipped to it so a sensor glitch stays in the space).
MAX_SPEED = 2.0


class Rewards:
    """The paper's reward constants (centimetres and seconds, as the paper tuned them), the
    defaults of the agent's rewards (``Agent.rewards``)."""

    per_cm_progress = 500.0
    per_second = -1000.0
    #: The whole reward of a step with a hole.
    hole = -50_000.0
    goal = 10_000.0
    #: Added to a step in which the game re-places the marble after the stall time.
    no_progress = -10_000.0


class MarbleMazeEnv(gymnasium.Env[npt.NDArray[np.float64], npt.NDArray[np.float32]]):
    """The simulated marble maze as a Gymnasium environment (see the module docs)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 60}

    def __init__(
        self,
        maze: Maze | str = "A",
        config: dict[str, Any] | None = None,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r} is not one of {self.metadata['render_modes']}")
        self.render_mode = render_mode
        self.sim = Simulator(maze, config=config, seed=0)
        # The game's trajectory is not needed step by step; keep long episodes cheap.
        self.sim.set_recording(False)
        self.maze = self.sim.maze
        self.table = self.sim.distance_table
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.sim.control_dt)}
        tilt = self.sim.max_tilt
        self.action_space = spaces.Box(low=-tilt, high=tilt, shape=(2,), dtype=np.float32)
        # Measured angles carry the sensor's quantisation: allow a margin beyond the tilt limit.
        angle = 1.5 * tilt
        low = np.array([0.0, 0.0, -MAX_SPEED, -MAX_SPEED, -angle, -angle])
        high = np.array([self.maze.width, self.maze.height, MAX_SPEED, MAX_SPEED, angle, angle])
        self._low, self._high = low, high
        self.observation_space = spaces.Box(low=low, high=high, dtype=np.float64)
        self._distance = 0.0
        self._time = 0.0

    def _observe(self, raw: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        obs: npt.NDArray[np.float64] = np.clip(raw[1:7], self._low, self._high)
        return obs

    def _info(self, true_state: npt.NDArray[np.float64], events: list[dict[str, Any]]) -> dict[str, Any]:
        return {
            "true_state": true_state,
            "events": events,
            "distance_to_goal": self._distance,
            "clock": self.sim.clock,
            "failures": self.sim.failures,
        }

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[npt.NDArray[np.float64], dict[str, Any]]:
        """A new game; the simulator's noise seed is drawn from the environment's generator."""
        super().reset(seed=seed)
        sim_seed = int(self.np_random.integers(0, 2**63 - 1))
        raw = self.sim.reset(seed=sim_seed)
        true_state = self.sim.true_state()
        self._distance = self.table.distance(true_state[1], true_state[2])
        self._time = self.sim.time
        return self._observe(raw), self._info(true_state, [])

    def step(
        self, action: npt.NDArray[np.float32]
    ) -> tuple[npt.NDArray[np.float64], float, bool, bool, dict[str, Any]]:
        """One control period commanding `action` (clamped to the tilt limit)."""
        raw, true_state, events = self.sim.step(np.asarray(action, dtype=np.float64))
        distance = self.table.distance(true_state[1], true_state[2])
        time = self.sim.time
        kinds = [e["event"] for e in events]
        terminated = "reached_goal" in kinds
        truncated = "time_limit" in kinds
        if "fell_in_hole" in kinds:
            # The agent's hole performance is worth the hole alone, whatever else it did.
            reward = Rewards.hole * kinds.count("fell_in_hole")
        else:
            # Progress is the marble's own: after a stall it counts to where the marble was,
            # not to where the game put it back, a few cm ahead. Time is simulated time: the
            # penalty the clock adds for a stall is charged as the agent charges it.
            moved_to = next((self.table.distance(*e["at"]) for e in events if "replaced_at" in e), distance)
            reward = Rewards.per_cm_progress * m_to_cm(self._distance - moved_to)
            reward += Rewards.per_second * (time - self._time)
            reward += Rewards.no_progress * kinds.count("no_progress")
            if terminated:
                reward += Rewards.goal
        self._distance, self._time = distance, time
        return self._observe(raw), float(reward), terminated, truncated, self._info(true_state, events)

    def render(self) -> npt.NDArray[np.uint8] | None:
        """An RGB image (H, W, 3) of the board with the marble, for ``render_mode="rgb_array"``."""
        if self.render_mode != "rgb_array":
            return None
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from matplotlib.patches import Circle

        from marblemaze.plots import MARBLE_COLOR, draw_maze

        fig = Figure(figsize=(4.0, 4.0 * self.maze.height / self.maze.width), dpi=100)
        canvas = FigureCanvasAgg(fig)
        ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
        draw_maze(ax, self.maze)
        ax.set_axis_off()
        s = self.sim.true_state()
        ax.add_patch(Circle((s[1], s[2]), self.maze.marble_radius, color=MARBLE_COLOR))
        canvas.draw()  # type: ignore[no-untyped-call]
        rgba = canvas.buffer_rgba()  # type: ignore[no-untyped-call]
        image: npt.NDArray[np.uint8] = np.asarray(rgba)[:, :, :3].copy()
        return image


if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="marblemaze.gym:MarbleMazeEnv")
