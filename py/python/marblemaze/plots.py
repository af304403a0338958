"""The paper's figures with matplotlib, saved as PNG.

- ``learning_curves``: time to reach the goal per game, mean over trials with a band of one
  standard deviation (the paper's Fig. 8 and 9, Fig. 5 for a single run).
- ``marble_path``: the marble's path over the maze with its walls, holes and printed path (the
  paper's Fig. 6 and 7).
- ``draw_maze`` draws a maze on any matplotlib ``Axes`` (the two above and the Gymnasium
  environment's ``render`` use it).

Figures are built on ``matplotlib.figure.Figure`` directly, never through ``pyplot``, so plotting
changes no global state and needs no display. A figure is written to a temporary file beside
`path` and renamed over it once complete, so a failed save leaves what was at `path` as it was.
"""

from __future__ import annotations

import os
import secrets
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon

from marblemaze._marblemaze import Maze

__all__ = ["draw_maze", "learning_curves", "marble_path", "wall_polygon"]

WALL_COLOR = "#5b3a1e"
HOLE_COLOR = "#111111"
PATH_COLOR = "#d62728"
MARBLE_COLOR = "#1f77b4"


def wall_polygon(wall: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """The four corners, shape (4, 2), of a wall row (ax, ay, bx, by, thickness)."""
    ax_, ay, bx, by, t = np.asarray(wall, dtype=np.float64)
    d = np.array([bx - ax_, by - ay])
    n = np.hypot(*d)
    if n == 0.0:
        raise ValueError(f"wall ({ax_}, {ay})-({bx}, {by}) has zero length")
    normal = np.array([-d[1], d[0]]) / n * (t / 2.0)
    a, b = np.array([ax_, ay]), np.array([bx, by])
    return np.array([a + normal, b + normal, b - normal, a - normal])


def draw_maze(ax: Axes, maze: Maze, *, printed_path: bool = True, border: bool = True) -> None:
    """Draw the maze on `ax` in board coordinates (metres): walls, holes, goal and printed path."""
    walls = maze.all_walls if border else maze.walls
    for w in walls:
        ax.add_patch(Polygon(wall_polygon(w), closed=True, facecolor=WALL_COLOR, edgecolor="none"))
    for cx, cy, r in maze.holes:
        ax.add_patch(Circle((cx, cy), r, facecolor=HOLE_COLOR, edgecolor="none"))
    gx, gy = maze.goal_center
    ax.add_patch(Circle((gx, gy), maze.goal_radius, facecolor="#2ca02c", alpha=0.3, edgecolor="#2ca02c"))
    if printed_path:
        p = maze.path
        ax.plot(p[:, 0], p[:, 1], color=PATH_COLOR, linestyle="--", linewidth=1.0, label="printed path")
    sx, sy = maze.start
    ax.plot([sx], [sy], marker="o", markersize=4, color=PATH_COLOR)
    pad = 0.012
    ax.set_xlim(-pad, maze.width + pad)
    ax.set_ylim(-pad, maze.height + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def _save(fig: Figure, path: str | os.PathLike[str]) -> Path:
    """Write `fig` as a PNG at `path` atomically: to a temporary sibling, then renamed over it."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    while True:
        # Same directory (the rename cannot cross file systems) and the same suffix. O_EXCL never
        # touches a file already at the name; mode 0o666 gets the umask, as a plain open would.
        tmp = out.with_name(f".{out.stem}.{secrets.token_hex(4)}.tmp{out.suffix}")
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            continue
        break
    try:
        with os.fdopen(fd, "wb") as f:
            fig.savefig(f, format="png", dpi=fig.dpi)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, out)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    _sync_dir(out.parent)
    return out


def _sync_dir(directory: Path) -> None:
    """Make a rename in `directory` durable where the platform allows (not all can open one)."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def marble_path(
    maze: Maze,
    trajectory: Mapping[str, npt.ArrayLike],
    path: str | os.PathLike[str],
    *,
    title: str | None = None,
    observed: bool = False,
    dpi: int = 150,
) -> Path:
    """Save the marble's path over the maze as a PNG at `path` and return it.

    `trajectory` is a dict of arrays like ``GameResult.trajectory`` (keys ``true_x``/``true_y``, or
    ``observed_x``/``observed_y`` with ``observed=True``), or any dict with ``x`` and ``y``.
    Jumps longer than 2 cm between samples (the marble re-placed after a failure) are drawn as gaps.
    """
    kx, ky = ("observed_x", "observed_y") if observed else ("true_x", "true_y")
    if kx not in trajectory:
        kx, ky = "x", "y"
    if kx not in trajectory or ky not in trajectory:
        raise KeyError(f"trajectory needs arrays `{kx}` and `{ky}`; it has {sorted(trajectory)}")
    x = np.asarray(trajectory[kx], dtype=np.float64)
    y = np.asarray(trajectory[ky], dtype=np.float64)
    if x.shape != y.shape or x.ndim != 1:
        raise ValueError(f"trajectory `{kx}` and `{ky}` must be 1-D arrays of one length, got {x.shape} and {y.shape}")
    fig = Figure(figsize=(6.0, 6.0 * maze.height / maze.width + 0.6), dpi=dpi)
    ax = fig.add_subplot()
    draw_maze(ax, maze)
    if len(x) > 0:
        jump = np.hypot(np.diff(x), np.diff(y)) > 0.02
        xs, ys = x.copy(), y.copy()
        # NaN breaks the line at a re-placement so no false stroke crosses the walls.
        breaks = np.flatnonzero(jump) + 1
        xs = np.insert(xs, breaks, np.nan)
        ys = np.insert(ys, breaks, np.nan)
        ax.plot(xs, ys, color=MARBLE_COLOR, linewidth=1.2, label="marble")
    ax.legend(loc="upper right", fontsize="small")
    if title:
        ax.set_title(title)
    fig.tight_layout()
    return _save(fig, path)


def learning_curves(
    curves: Mapping[str, npt.ArrayLike],
    path: str | os.PathLike[str],
    *,
    title: str | None = None,
    xlabel: str = "Game",
    ylabel: str = "Time to reach the goal (s)",
    practice_starts: int | None = None,
    games: Sequence[int] | None = None,
    dpi: int = 150,
) -> Path:
    """Save learning curves as a PNG at `path` and return it.

    Each value of `curves` is an array of shape (trials, games) (or (games,) for one run), one
    value per game (e.g. the time to reach the goal). The line is the mean over trials, the band
    one standard deviation either side (the paper's Fig. 8 and 9). `practice_starts` draws a
    vertical line at the first game of learning from practice (101 in the paper's simulator study).
    `games` numbers the games (default 1, 2, ...).
    """
    if not curves:
        raise ValueError("learning_curves: no curves given")
    fig = Figure(figsize=(7.0, 4.5), dpi=dpi)
    ax = fig.add_subplot()
    for label, values in curves.items():
        v = np.asarray(values, dtype=np.float64)
        if v.ndim == 1:
            v = v[np.newaxis, :]
        if v.ndim != 2 or v.shape[1] == 0:
            raise ValueError(f"curve `{label}`: expected shape (trials, games), got {v.shape}")
        x = np.arange(1, v.shape[1] + 1) if games is None else np.asarray(games)
        if x.shape != (v.shape[1],):
            raise ValueError(f"curve `{label}`: {v.shape[1]} games but {x.shape} game numbers")
        with warnings.catch_warnings():
            # A game no trial finished (all NaN) is a gap in the line, not an error.
            warnings.simplefilter("ignore", RuntimeWarning)
            mean = np.nanmean(v, axis=0)
            std = np.nanstd(v, axis=0)
        (line,) = ax.plot(x, mean, linewidth=1.2, label=label)
        if v.shape[0] > 1:
            ax.fill_between(x, mean - std, mean + std, color=line.get_color(), alpha=0.2, linewidth=0)
    if practice_starts is not None:
        ax.axvline(practice_starts, color="grey", linestyle=":", linewidth=1.0)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_ylim(bottom=0)
    ax.legend(fontsize="small")
    if title:
        ax.set_title(title)
    fig.tight_layout()
    return _save(fig, path)
