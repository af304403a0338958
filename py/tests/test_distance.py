"""The distance-to-goal table seen from Python: a 2-D array, scalar and vectorised look-ups."""

import numpy as np
import pytest

import marblemaze as mm


@pytest.fixture(scope="module")
def tutorial() -> mm.Maze:
    return mm.Maze.builtin("tutorial")


@pytest.fixture(scope="module")
def table(tutorial: mm.Maze) -> mm.DistanceTable:
    return mm.DistanceTable(tutorial)


def test_values_array(table: mm.DistanceTable, tutorial: mm.Maze) -> None:
    nx, ny = table.shape
    assert table.cell_size == mm.DEFAULT_CELL == 0.002
    v = table.values
    assert v.shape == (ny, nx) and v.dtype == np.float64
    assert nx * table.cell_size == pytest.approx(tutorial.width, abs=table.cell_size)
    assert ny * table.cell_size == pytest.approx(tutorial.height, abs=table.cell_size)
    # Cells inside the wall (y = 60 mm, x < 110 mm) are blocked, open cells are finite.
    x, y = table.cell_center(20, 30)
    assert (x, y) == pytest.approx((0.041, 0.061))
    assert np.isinf(v[30, 20])
    assert np.isfinite(v[45, 20])
    assert table.extent == pytest.approx((0.0, nx * 0.002, 0.0, ny * 0.002))
    with pytest.raises(ValueError, match="outside the table"):
        table.cell_center(nx, 0)


def test_distance_along_the_path(table: mm.DistanceTable, tutorial: mm.Maze) -> None:
    sx, sy = tutorial.start
    assert table.distance(sx, sy) == pytest.approx(tutorial.path_length, abs=0.004)
    gx, gy = tutorial.goal_center
    assert table.distance(gx, gy) == pytest.approx(0.0, abs=0.004)
    # 5 cm further right along the top lane is 5 cm closer to the goal.
    assert table.distance(sx, sy) - table.distance(sx + 0.05, sy) == pytest.approx(0.05, abs=0.003)
    pts = np.array([[sx, sy], [gx, gy], [0.135, 0.05]])
    d = table.distances(pts)
    assert d.shape == (3,) and d.dtype == np.float64
    assert d.tolist() == [table.distance(*p) for p in pts.tolist()]
    with pytest.raises(ValueError, match=r"shape \(n, 2\)"):
        table.distances(np.zeros((3, 3)))
    with pytest.raises(TypeError):
        table.distances(np.zeros(3))


def test_desired_direction_follows_the_path(table: mm.DistanceTable, tutorial: mm.Maze) -> None:
    assert table.desired_direction(*tutorial.start) == mm.Direction4.PosX
    assert table.desired_direction(0.135, 0.050) == mm.Direction4.NegY
    assert table.desired_direction(0.080, 0.030) == mm.Direction4.NegX


def test_point_ahead_and_path_position(table: mm.DistanceTable, tutorial: mm.Maze) -> None:
    sx, sy = tutorial.start
    px, py = table.point_ahead(sx, sy, 0.03)
    assert (px, py) == pytest.approx((sx + 0.03, sy), abs=0.003)
    assert table.path_position(px, py) == pytest.approx(0.03, abs=0.003)


def test_bad_cell_size(tutorial: mm.Maze) -> None:
    with pytest.raises(ValueError, match="cell size"):
        mm.DistanceTable(tutorial, cell=-1.0)


@pytest.mark.parametrize(("x", "y"), [(np.nan, np.nan), (0.05, np.inf), (-np.inf, 0.05), (np.nan, 0.05)])
def test_points_that_are_not_finite_are_refused(table: mm.DistanceTable, x: float, y: float) -> None:
    # The table clamps any point to its nearest cell: a NaN would read cell (0, 0).
    for query in (table.distance, table.desired_direction, table.path_position):
        with pytest.raises(ValueError, match="not a finite point"):
            query(x, y)
    with pytest.raises(ValueError, match="not a finite point"):
        table.point_ahead(x, y, 0.03)
    with pytest.raises(ValueError, match=r"points: row 1 \("):
        table.distances(np.array([[0.05, 0.09], [x, y]]))


def test_a_distance_ahead_that_is_not_finite_is_refused(table: mm.DistanceTable) -> None:
    with pytest.raises(ValueError, match="ahead"):
        table.point_ahead(0.05, 0.09, np.nan)


def test_points_of_another_dtype(table: mm.DistanceTable) -> None:
    pts = np.array([[0.05, 0.09], [0.135, 0.05]])
    small = pts.astype(np.float32)
    np.testing.assert_array_equal(table.distances(small), table.distances(small.astype(np.float64)))
    with pytest.raises(TypeError, match="points: expected a float64 array, got complex128"):
        table.distances(pts.astype(np.complex128))
