"""Compiled core of the `marblemaze` package: mazes, simulator and policies (Rust)."""

import os
from typing import Any, final

import numpy as np
import numpy.typing as npt

_F64 = npt.NDArray[np.float64]
_Action = npt.ArrayLike

__version__: str
G: float
M_PER_CM: float
DEFAULT_CELL: float
OBSERVATION_FIELDS: tuple[str, str, str, str, str, str, str]
TRUE_STATE_FIELDS: tuple[str, str, str, str, str, str, str, str, str]

class MazeError(ValueError):
    """A maze file or a built-in name that cannot be used; the message names the file, the field and the fault."""

class SimConfigError(ValueError):
    """A simulator configuration that cannot be used; the message names the field and the fault."""

@final
class Direction4:
    """One of the four movement directions parallel and perpendicular to the maze walls."""

    PosX: Direction4
    PosY: Direction4
    NegX: Direction4
    NegY: Direction4
    def __int__(self) -> int: ...
    def unit(self) -> tuple[float, float]:
        """The unit vector (x, y) of this direction."""
    def left(self) -> Direction4:
        """The direction 90 degrees counter-clockwise ("left" when this one is "forward")."""
    def right(self) -> Direction4:
        """The direction 90 degrees clockwise ("right" when this one is "forward")."""
    def reverse(self) -> Direction4:
        """The opposite direction."""
    def to_local(self, v: tuple[float, float]) -> tuple[float, float]:
        """A board-frame vector in the local frame of this direction: (forward, left)."""
    def to_board(self, local: tuple[float, float]) -> tuple[float, float]:
        """Inverse of `to_local`."""
    @staticmethod
    def nearest(v: tuple[float, float]) -> Direction4 | None:
        """The direction nearest to (x, y); None for a zero or non-finite vector."""
    @staticmethod
    def all() -> list[Direction4]:
        """All four, counter-clockwise from +x."""

@final
class Maze:
    """A valid maze (metres). Build with `Maze.builtin`, `Maze.load`, `Maze.resolve` or `Maze.from_toml`."""

    @staticmethod
    def builtin(name: str) -> Maze:
        """A built-in board: "A" (the default), "B" or "tutorial"; case-insensitive."""
    @staticmethod
    def builtin_names() -> list[str]:
        """The names `Maze.builtin` accepts, the default first."""
    @staticmethod
    def load(path: str | os.PathLike[str]) -> Maze:
        """Read and check a maze file (TOML)."""
    @staticmethod
    def resolve(name_or_path: str) -> Maze:
        """A built-in board when `name_or_path` names one, else the maze file at that path."""
    @staticmethod
    def from_toml(text: str, origin: str = "<string>") -> Maze:
        """Parse and check a maze file's text; `origin` names it in error messages."""
    def to_toml(self) -> str:
        """The maze in the file format; `Maze.from_toml` reads it back to an equal maze."""
    @property
    def name(self) -> str:
        """Human-readable name."""
    @property
    def width(self) -> float:
        """Playing field width (x), metres."""
    @property
    def height(self) -> float:
        """Playing field height (y), metres."""
    @property
    def start(self) -> tuple[float, float]:
        """Where the marble starts, (x, y) metres."""
    @property
    def goal_center(self) -> tuple[float, float]:
        """Centre of the goal region, (x, y) metres."""
    @property
    def goal_radius(self) -> float:
        """Radius of the goal region, metres."""
    @property
    def marble_radius(self) -> float:
        """Marble radius the maze is laid out for, metres."""
    @property
    def walls(self) -> _F64:
        """Interior walls, shape (n, 5): ax, ay, bx, by, thickness (metres)."""
    @property
    def border_walls(self) -> _F64:
        """The frame round the field (bottom, right, top, left), shape (4, 5) like `walls`."""
    @property
    def all_walls(self) -> _F64:
        """Border walls then interior walls, shape (4 + n, 5) like `walls`."""
    @property
    def holes(self) -> _F64:
        """Holes, shape (n, 3): centre x, centre y, radius (metres)."""
    @property
    def path(self) -> _F64:
        """The printed path from start to goal, shape (n, 2), metres."""
    @property
    def path_length(self) -> float:
        """Length of the printed path, metres."""
    def is_free(self, x: float, y: float) -> bool:
        """True when a marble centred at (x, y) overlaps no wall and is not over a hole."""

@final
class DistanceTable:
    """The distance-to-goal table of a maze (metres along the printed path)."""

    def __new__(cls, maze: Maze, cell: float = ...) -> DistanceTable: ...
    def distance(self, x: float, y: float) -> float:
        """Distance from (x, y) to the goal along the printed path, metres (finite everywhere)."""
    def distances(self, points: npt.NDArray[np.float64]) -> _F64:
        """`distance` at each row of an (n, 2) array of points; shape (n,)."""
    def desired_direction(self, x: float, y: float) -> Direction4:
        """The desired movement direction at (x, y)."""
    def point_ahead(self, x: float, y: float, ahead: float) -> tuple[float, float]:
        """A free spot on the printed path about `ahead` metres closer to the goal than (x, y)."""
    def path_position(self, x: float, y: float) -> float:
        """Arc length along the printed path from its start to the point nearest (x, y), metres."""
    @property
    def cell_size(self) -> float:
        """The cell side, metres."""
    @property
    def shape(self) -> tuple[int, int]:
        """Number of cells along x and y: (nx, ny)."""
    @property
    def values(self) -> _F64:
        """The table, shape (ny, nx), indexed [iy, ix]; inf where the marble's centre cannot be."""
    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(x0, x1, y0, y1) of the table's cells, metres (matplotlib's `extent`)."""
    def cell_center(self, ix: int, iy: int) -> tuple[float, float]:
        """The centre (x, y) of cell (ix, iy)."""

@final
class GameResult:
    """The outcome of a game: scalars as attributes, the trajectory as a dict of arrays."""

    @property
    def reached_goal(self) -> bool:
        """True when the marble reached the goal."""
    @property
    def time_s(self) -> float:
        """The clock at the end, penalties included, s."""
    @property
    def failures(self) -> int:
        """Holes and stalls."""
    @property
    def path_length_m(self) -> float:
        """Length of the maze's printed path, m."""
    @property
    def avg_velocity_m_s(self) -> float:
        """Mean true speed over the simulated time (penalties excluded), m/s."""
    @property
    def avg_velocity_cm_s(self) -> float:
        """The same in cm/s, as the paper reports it."""
    @property
    def trajectory(self) -> dict[str, _F64]:
        """One float64 array per quantity, one entry per control period."""
    def summary(self) -> dict[str, float | int | bool]:
        """The scalars as a dict."""

@final
class Simulator:
    """A simulated marble maze: physics, servos, a vision-like sensor and the game's rules."""

    def __new__(
        cls,
        maze: Maze | str | os.PathLike[str] | None = None,
        config: dict[str, Any] | None = None,
        seed: int = 0,
    ) -> Simulator: ...
    def reset(self, seed: int = 0) -> _F64:
        """A new game; returns the observation."""
    def step(self, action: _Action) -> tuple[_F64, _F64, list[dict[str, Any]]]:
        """One control period commanding `action` = (angle_x, angle_y) rad: (observation, true_state, events)."""
    def run_steps(self, action: _Action, steps: int) -> tuple[int, list[dict[str, Any]]]:
        """Hold `action` for up to `steps` control periods without the GIL: (periods stepped, events)."""
    def observation(self) -> _F64:
        """What the robot sees now, laid out as `OBSERVATION_FIELDS`."""
    def true_state(self) -> _F64:
        """The true state now, laid out as `TRUE_STATE_FIELDS`."""
    def result(self) -> GameResult:
        """The game's result so far (final once `is_done`)."""
    def place_marble(self, x: float, y: float, vx: float = 0.0, vy: float = 0.0) -> None:
        """Put the marble at (x, y) with velocity (vx, vy) at once."""
    def set_board_angles(self, angle_x: float, angle_y: float) -> None:
        """Set the actual board angles at once (clamped), the servos at rest there."""
    def set_recording(self, on: bool) -> None:
        """Record the trajectory (on by default)."""
    @property
    def maze(self) -> Maze:
        """The maze."""
    @property
    def distance_table(self) -> DistanceTable:
        """The maze's distance-to-goal table."""
    @property
    def config(self) -> dict[str, Any]:
        """The configuration as a nested dict (the keys `Simulator(config=...)` accepts)."""
    @property
    def max_tilt(self) -> float:
        """Largest board angle on each axis, radians."""
    @property
    def control_dt(self) -> float:
        """One control period, s."""
    @property
    def physics_dt(self) -> float:
        """One physics tick, s."""
    @property
    def time(self) -> float:
        """Simulated time since the game started (no penalties), s."""
    @property
    def clock(self) -> float:
        """The game clock, penalties included, s."""
    @property
    def failures(self) -> int:
        """Failures (holes and stalls) so far."""
    @property
    def is_done(self) -> bool:
        """True when the game is over (goal or time limit)."""
    @property
    def touching_wall(self) -> bool:
        """True when the marble touches a wall now."""

def m_to_cm(m: float) -> float:
    """Metres to centimetres."""

def cm_to_m(cm: float) -> float:
    """Centimetres to metres."""

def rad_to_deg(rad: float) -> float:
    """Radians to degrees."""

def deg_to_rad(deg: float) -> float:
    """Degrees to radians."""
