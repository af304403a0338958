"""Mazes from Python: built-in boards and files, arrays of walls/holes/path, errors as ValueError."""

from pathlib import Path

import numpy as np
import pytest

import marblemaze as mm


def test_builtin_boards_and_their_arrays() -> None:
    assert mm.Maze.builtin_names()[0] == "A"
    assert set(mm.Maze.builtin_names()) >= {"A", "B", "tutorial"}
    a = mm.Maze.builtin("a")  # case-insensitive
    assert a.name == "A"
    assert (a.width, a.height) == pytest.approx((0.276, 0.231))
    assert a.walls.dtype == np.float64 and a.walls.ndim == 2 and a.walls.shape[1] == 5
    assert a.border_walls.shape == (4, 5)
    assert a.all_walls.shape == (4 + a.walls.shape[0], 5)
    np.testing.assert_array_equal(a.all_walls[4:], a.walls)
    assert a.holes.shape[1] == 3 and a.holes.shape[0] > 0
    assert a.path.shape[1] == 2
    assert a.path[0] == pytest.approx(a.start)
    assert a.path[-1] == pytest.approx(a.goal_center)
    seg = np.diff(a.path, axis=0)
    assert a.path_length == pytest.approx(np.hypot(seg[:, 0], seg[:, 1]).sum())
    assert a.marble_radius == pytest.approx(0.006)
    assert a.is_free(*a.start)
    assert not a.is_free(-0.01, 0.1)


def test_tutorial_layout_matches_its_file() -> None:
    t = mm.Maze.resolve("tutorial")
    assert t.walls.tolist() == [[0.0, 0.060, 0.110, 0.060, 0.005]]
    np.testing.assert_allclose(t.holes, [[0.140, 0.100, 0.0075], [0.075, 0.010, 0.0075]])
    assert t.goal_radius == pytest.approx(0.012)


def test_toml_round_trip_and_load(tmp_path: Path) -> None:
    b = mm.Maze.builtin("B")
    again = mm.Maze.from_toml(b.to_toml())
    assert again == b
    f = tmp_path / "b.toml"
    f.write_text(b.to_toml())
    assert mm.Maze.load(f) == b
    assert mm.Maze.load(str(f)) == b
    assert mm.Maze.resolve(str(f)) == b


def test_unknown_builtin_is_a_value_error_naming_the_known_ones() -> None:
    with pytest.raises(ValueError, match="no built-in maze is called `Z`.*A, B, tutorial") as e:
        mm.Maze.builtin("Z")
    assert isinstance(e.value, mm.MazeError)


def test_invalid_field_names_file_and_field() -> None:
    text = mm.Maze.builtin("tutorial").to_toml().replace("thickness = 0.005", "thickness = -0.005")
    with pytest.raises(mm.MazeError, match=r"my_board\.toml: field `walls\[0\]\.thickness`"):
        mm.Maze.from_toml(text, "my_board.toml")


def test_bad_files() -> None:
    with pytest.raises(ValueError, match="missing field `version`"):
        mm.Maze.from_toml("name = 'x'\n", "x.toml")
    with pytest.raises(ValueError, match="version 7 is not supported"):
        mm.Maze.from_toml("version = 7\n", "x.toml")
    with pytest.raises(FileNotFoundError, match="no_such_maze.toml"):
        mm.Maze.load("no_such_maze.toml")
    with pytest.raises(FileNotFoundError):
        mm.Maze.resolve("no_such_maze.toml")
