"""Compiled core of the `marblemaze` package: mazes, simulator and policies (Rust)."""

import os
from collections.abc import Sequence
from typing import Any, final

import numpy as np
import numpy.typing as npt

_F64 = npt.NDArray[np.float64]
_Action = npt.ArrayLike
# Array arguments: float64, or any dtype numpy casts to it without loss (float32, int32, ...).
_Floats = npt.NDArray[np.floating[Any] | np.integer[Any]]
# Integer codes: any integer dtype whose values fit the codes' type (uint8 labels and features,
# uint64 states); other values are a ValueError, other dtypes a TypeError naming the argument.
_Codes = npt.NDArray[np.integer[Any] | np.bool_]

__version__: str
G: float
M_PER_CM: float
DEFAULT_CELL: float
OBSERVATION_FIELDS: tuple[str, str, str, str, str, str, str]
TRUE_STATE_FIELDS: tuple[str, str, str, str, str, str, str, str, str]

class MazeError(ValueError):
    """A maze file or a built-in name that cannot be used; the message names the file, the field and the fault."""

class PolicyError(ValueError):
    """A bad policy parameter, query, data point or policy file; the message names which."""

class RecordingError(ValueError):
    """A recording that cannot be read (truncated or corrupt); the message names the file and the fault."""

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
        """Distance from (x, y) to the goal along the printed path, metres (finite everywhere).

        A point that is not finite is a ``ValueError`` (here and in every query of a point)."""
    def distances(self, points: _Floats) -> _F64:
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
        """Put the marble at (x, y) with velocity (vx, vy) at once; ValueError for a NaN or infinite
        value, a coordinate beyond 100 m or a speed beyond 100 m/s."""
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

@final
class Feature:
    """One direction's feature, Table I's values; `int(feature)` is the code policies compare."""

    Nothing: Feature
    Wall: Feature
    Corner: Feature
    Hole: Feature
    WallEnd: Feature
    WallEdge: Feature
    WallCorner: Feature
    WallHole: Feature
    def __int__(self) -> int: ...
    @property
    def paper_name(self) -> str:
        """The paper's name, as printed in Table I (e.g. "Wall/End")."""

@final
class MazeGeometry:
    """The shapes of a maze's walls and holes with the queries the local features need (metres)."""

    def __new__(cls, maze: Maze) -> MazeGeometry: ...
    @property
    def marble_radius(self) -> float:
        """The marble radius the features are computed for, metres."""
    def local_features(self, x: float, y: float, forward: Direction4) -> dict[str, Feature]:
        """The features seen from (x, y) moving toward `forward`: keys forward, left, reverse, right.

        A point, vector, angle or distance that is not finite is a ``ValueError`` (here and in
        every query), except that `ray_to_wall` and `ray_to_hole` take ``max=inf`` (an unbounded
        ray)."""
    def local_feature_codes(self, points: _Floats, forwards: Sequence[Direction4]) -> npt.NDArray[np.uint8]:
        """Feature codes at each row of an (n, 2) array of points; shape (n, 4) uint8."""
    def local_state(
        self, x: float, y: float, vx: float, vy: float, angle_x: float, angle_y: float, forward: Direction4
    ) -> dict[str, Any]:
        """The local state: "forward", "features", "velocity" and "angles" as (forward, left) pairs."""
    def ray_to_wall(self, x: float, y: float, dx: float, dy: float, max: float) -> tuple[float, int] | None:
        """The first wall hit along (dx, dy) within `max` m: (distance, index into `Maze.all_walls`)."""
    def ray_to_hole(self, x: float, y: float, dx: float, dy: float, max: float) -> tuple[float, int] | None:
        """The first hole a marble moving along (dx, dy) would overlap within `max` m: (distance, index)."""
    def hole_at(self, x: float, y: float, margin: float = 0.0) -> int | None:
        """The hole whose rim, grown by `margin`, contains (x, y)."""
    def corner_ahead(self, x: float, y: float, direction: Direction4) -> tuple[float, float] | None:
        """Where a marble rolling toward `direction` comes to rest in a corner."""
    def wall_end_ahead(
        self, x: float, y: float, direction: Direction4, side: Direction4
    ) -> tuple[float, float] | None:
        """Where the wall on `side` ends, looking along `direction`."""

@final
class Decision:
    """A decision of a `Policy`: primitive (label), chosen point, neighbours and regressed outcome."""

    @property
    def label(self) -> int:
        """The primitive type: the label of the nearest applicable point."""
    @property
    def chosen(self) -> int:
        """The nearest applicable point's id (row of the data given to the policy)."""
    @property
    def state(self) -> int:
        """The state the decision was made in."""
    @property
    def outcome(self) -> _F64:
        """The kernel regression of the neighbours' outcomes (equation 1)."""
    @property
    def neighbours(self) -> dict[str, npt.NDArray[Any]]:
        """The points used, nearest first: point, distance, scale, scaled_distance, kernel, weight."""

@final
class Policy:
    """The paper's memory-based policy: data points, an exact index, a Q table and C, beta, gamma, N, delta."""

    def __new__(
        cls,
        continuous: _Floats,
        labels: _Codes,
        outcomes: _Floats,
        weights: Sequence[float],
        *,
        features: _Codes | None = None,
        feature_weight: float = 1.0,
        initial_q: float = 0.0,
        beta: float = 1000.0,
        gamma: float = 0.1,
        neighbours: int = 3,
        delta: float = 10.0,
    ) -> Policy: ...
    @staticmethod
    def paper_global(
        continuous: _Floats,
        labels: _Codes,
        outcomes: _Floats,
        *,
        initial_q: float = 0.0,
        beta: float = 1000.0,
        gamma: float = 0.1,
        neighbours: int = 3,
        delta: float = 10.0,
    ) -> Policy:
        """The paper's global representation (x, y, vx, vy, angle_x, angle_y), weights 100, 100, 1, 1, 1, 1."""
    @staticmethod
    def paper_local(
        continuous: _Floats,
        features: _Codes,
        labels: _Codes,
        outcomes: _Floats,
        *,
        initial_q: float = 0.0,
        beta: float = 1000.0,
        gamma: float = 0.1,
        neighbours: int = 3,
        delta: float = 10.0,
    ) -> Policy:
        """The paper's local representation (v_f, v_l, angle_f, angle_l) weighted 10, 10, 1, 1, four features."""
    @staticmethod
    def load(path: str | os.PathLike[str]) -> Policy:
        """Read a policy written by `save`."""
    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the policy to `path` atomically."""
    def decide(
        self,
        continuous: npt.ArrayLike,
        features: bytes | npt.ArrayLike | None = None,
        state: int = 0,
        *,
        applicable: Sequence[int] | None = None,
        locked_out: int | None = None,
        excluding: Sequence[int] | None = None,
    ) -> Decision | None:
        """Select a primitive and regress its subgoal; None when no point is applicable."""
    def decide_many(
        self,
        continuous: _Floats,
        features: _Codes | None = None,
        states: _Codes | None = None,
    ) -> tuple[npt.NDArray[np.int16], _F64]:
        """`decide` for every row without the GIL: (labels, -1 where none; outcomes, NaN there)."""
    def update(self, decision: Decision, reward: float, next: Decision | float | None = None) -> float:
        """Equation 3 with reward `reward`; `next` a Decision, a value or None (terminal). Returns the target."""
    def q_value(self, state: int, point: int) -> float:
        """Q(state, point)."""
    def expected_value(self, decision: Decision) -> float:
        """The expected max Q of the state `decision` was made in."""
    def __len__(self) -> int: ...
    @property
    def params(self) -> dict[str, float]:
        """The learning parameters: initial_q, beta, gamma, neighbours, delta."""
    @property
    def q_entries(self) -> int:
        """Number of (state, point) pairs with a Q value of their own."""

@final
class GridDiscretiser:
    """A grid over a continuous state giving the integer state keys Q is stored under."""

    def __new__(cls, axes: Sequence[tuple[float, float, int]], codes: int = 0) -> GridDiscretiser: ...
    def key(self, state: Sequence[float], codes: Sequence[int] | None = None) -> int:
        """The key of a state (with its categorical codes when the grid has some)."""
    def cells(self, state: Sequence[float]) -> list[int]:
        """The cell index of a state along each axis."""

@final
class Agent:
    """The paper's learning agent: a memory of observed primitives, a Q table and the rules; built from observation."""

    def __new__(
        cls,
        maze: Maze | str | os.PathLike[str] | None = None,
        condition: str = "LG",
        *,
        teacher_games: int | None = None,
        observations: Sequence[dict[str, Any] | str | os.PathLike[str]] | None = None,
        seed: int = 1,
        config: dict[str, Any] | None = None,
    ) -> Agent: ...
    def play_game(
        self, env: Simulator | Maze | str | os.PathLike[str] | None = None, practice: bool = False, *, seed: int | None = None
    ) -> dict[str, Any]:
        """Play one game without the GIL (learning from it with `practice`): scalars, "result" and "decisions"."""
    def decide(
        self,
        observation: npt.ArrayLike,
        maze: Maze | str | os.PathLike[str] | None = None,
        *,
        last_point: int | None = None,
        corner_locked: bool = False,
    ) -> dict[str, Any] | None:
        """What the agent would decide at `observation` (7 or 6 numbers), without playing or learning."""
    @property
    def condition(self) -> str:
        """The learning condition: "GG", "LG" or "LL"."""
    @property
    def config(self) -> dict[str, Any]:
        """The configuration as a nested dict (the keys `Agent(config=...)` accepts, and the condition)."""
    @property
    def rewards(self) -> dict[str, float]:
        """per_cm_progress, per_second, hole, goal, no_progress; assign a dict to change some of them."""
    @rewards.setter
    def rewards(self, rewards: dict[str, float]) -> None: ...
    @property
    def database_size(self) -> int:
        """Number of observed primitive performances in the memory."""
    @property
    def q_entries(self) -> int:
        """Number of (state, point) pairs with a Q value of their own."""
    @property
    def games_played(self) -> int:
        """Games played since the agent was built or loaded."""
    @property
    def seed(self) -> int:
        """The seed the teacher games and the default game seeds are drawn from."""
    @property
    def maze(self) -> Maze:
        """The maze the agent plays now: that of its last game or decision, at first the one observed."""
    def policy(self) -> Policy:
        """A copy of the memory-based policy, for analysis."""
    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the whole agent (configuration, maze, memory, Q table) to `path` atomically."""
    @staticmethod
    def load(path: str | os.PathLike[str], seed: int = 1) -> Agent:
        """Read an agent written by `save`."""

def play_teacher(
    maze: Maze | str | os.PathLike[str] | None = None, seed: int = 0, record: str | os.PathLike[str] | None = None
) -> dict[str, Any]:
    """One game of the built-in teacher: "maze", "seed", "performances", "events", "result"; recorded with `record`."""

def read_recording(path: str | os.PathLike[str]) -> dict[str, Any]:
    """A game recording read back: "player", "maze", "seed", "control_hz", "note", "steps", "events", ..."""

def segment(maze: Maze | str | os.PathLike[str], observations: _Floats) -> dict[str, Any]:
    """Cut observed play ((n, 7) as OBSERVATION_FIELDS) into primitive performances, as a dict of arrays.

    A value that is not finite, a position off the board, a speed beyond 100 m/s, an angle beyond
    90 degrees or a time not after the one before is a ``ValueError`` naming its column and row."""

def run_experiment(
    figure: str = "fig8",
    *,
    observe_maze: Maze | str | os.PathLike[str] | None = None,
    play_maze: Maze | str | os.PathLike[str] | None = None,
    conditions: Sequence[str] | None = None,
    trials: int | None = None,
    games: int | None = None,
    practice_from: int | None = None,
    teacher_games: int | None = None,
    drawn_games: int | None = None,
    threads: int = 0,
    seed: int = 1,
    rewards: dict[str, float] | None = None,
) -> dict[str, Any]:
    """One of the paper's experiments (fig5, fig8, fig9) on Rust threads; one entry per game, as a dict of arrays.

    `rewards` replaces the paper's rewards it names (the keys of `Agent.rewards`)."""

def m_to_cm(m: float) -> float:
    """Metres to centimetres."""

def cm_to_m(cm: float) -> float:
    """Centimetres to metres."""

def rad_to_deg(rad: float) -> float:
    """Radians to degrees."""

def deg_to_rad(deg: float) -> float:
    """Degrees to radians."""
