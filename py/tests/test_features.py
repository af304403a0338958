"""Local features (Table I) seen from Python."""

import numpy as np
import pytest

import marblemaze as mm

F = mm.Feature
D = mm.Direction4


@pytest.fixture(scope="module")
def geometry() -> mm.MazeGeometry:
    return mm.MazeGeometry(mm.Maze.builtin("tutorial"))


def test_tutorial_lane_features(geometry: mm.MazeGeometry) -> None:
    f = geometry.local_features(0.05, 0.09, D.PosX)
    assert f == {"forward": F.Hole, "left": F.Wall, "reverse": F.Corner, "right": F.Wall}
    assert geometry.local_features(0.05, 0.0685, D.PosX)["right"] == F.WallEnd
    assert F.WallEnd.paper_name == "Wall/End"
    assert [int(x) for x in (F.Nothing, F.Wall, F.Corner, F.Hole)] == [0, 1, 2, 3]


def test_feature_codes_array_matches_the_scalar_call(geometry: mm.MazeGeometry) -> None:
    pts = np.array([[0.05, 0.09], [0.05, 0.0685], [0.135, 0.05]])
    fwd = [D.PosX, D.PosX, D.NegY]
    codes = geometry.local_feature_codes(pts, fwd)
    assert codes.shape == (3, 4) and codes.dtype == np.uint8
    for row, p, d in zip(codes, pts, fwd, strict=True):
        f = geometry.local_features(p[0], p[1], d)
        assert row.tolist() == [int(f[k]) for k in ("forward", "left", "reverse", "right")]
    with pytest.raises(ValueError, match="2 forward directions"):
        geometry.local_feature_codes(pts, fwd[:2])


def test_local_state_frame(geometry: mm.MazeGeometry) -> None:
    s = geometry.local_state(0.135, 0.05, 0.01, -0.03, 0.02, -0.05, D.NegY)
    assert s["forward"] == D.NegY
    assert s["velocity"] == pytest.approx((0.03, 0.01))  # forward = -y, left = +x
    assert s["angles"] == pytest.approx((0.05, 0.02))
    assert set(s["features"]) == {"forward", "left", "reverse", "right"}


def test_geometry_queries(geometry: mm.MazeGeometry) -> None:
    assert geometry.marble_radius == pytest.approx(0.006)
    hit = geometry.ray_to_wall(0.05, 0.09, 0.0, -1.0, 1.0)
    assert hit is not None
    dist, wall = hit
    assert dist == pytest.approx(0.09 - 0.0625, abs=1e-6)  # the wall's top face
    assert wall == 4  # the first interior wall, after the four border walls
    assert geometry.ray_to_wall(0.05, 0.09, 0.0, -1.0, 0.01) is None
    assert geometry.hole_at(0.140, 0.100) == 0
    assert geometry.hole_at(0.05, 0.09) is None
    hole = geometry.ray_to_hole(0.05, 0.10, 1.0, 0.0, 1.0)
    assert hole is not None and hole[1] == 0
    # The lane's left end: the border wall at x = 0 and the interior wall's top face at
    # y = 0.0625, a marble radius from each.
    corner = geometry.corner_ahead(0.05, 0.09, D.NegX)
    assert corner == pytest.approx((0.006, 0.0625 + 0.006), abs=1e-6)


@pytest.mark.parametrize(("x", "y"), [(np.nan, np.nan), (0.05, np.inf), (-np.inf, 0.09)])
def test_points_that_are_not_finite_are_refused(geometry: mm.MazeGeometry, x: float, y: float) -> None:
    with pytest.raises(ValueError, match="not a finite point"):
        geometry.local_features(x, y, D.PosX)
    with pytest.raises(ValueError, match="not a finite point"):
        geometry.local_state(x, y, 0.0, 0.0, 0.0, 0.0, D.PosX)
    with pytest.raises(ValueError, match="not a finite point"):
        geometry.ray_to_wall(x, y, 0.0, -1.0, 1.0)
    with pytest.raises(ValueError, match="not a finite point"):
        geometry.ray_to_hole(x, y, 1.0, 0.0, 1.0)
    with pytest.raises(ValueError, match="not a finite point"):
        geometry.hole_at(x, y)
    with pytest.raises(ValueError, match="not a finite point"):
        geometry.corner_ahead(x, y, D.NegX)
    with pytest.raises(ValueError, match="not a finite point"):
        geometry.wall_end_ahead(x, y, D.PosX, D.NegY)
    with pytest.raises(ValueError, match=r"points: row 1 \("):
        geometry.local_feature_codes(np.array([[0.05, 0.09], [x, y]]), [D.PosX, D.PosX])


def test_other_arguments_that_are_not_finite_are_refused(geometry: mm.MazeGeometry) -> None:
    nan = float("nan")
    with pytest.raises(ValueError, match="velocity"):
        geometry.local_state(0.05, 0.09, nan, 0.0, 0.0, 0.0, D.PosX)
    with pytest.raises(ValueError, match="angles"):
        geometry.local_state(0.05, 0.09, 0.0, 0.0, 0.0, np.inf, D.PosX)
    with pytest.raises(ValueError, match="direction"):
        geometry.ray_to_wall(0.05, 0.09, nan, -1.0, 1.0)
    with pytest.raises(ValueError, match="max"):
        geometry.ray_to_hole(0.05, 0.09, 1.0, 0.0, nan)
    with pytest.raises(ValueError, match="max"):
        geometry.ray_to_wall(0.05, 0.09, 0.0, -1.0, -np.inf)
    # An unbounded ray is a question, not an error.
    assert geometry.ray_to_wall(0.05, 0.09, 0.0, -1.0, np.inf) == geometry.ray_to_wall(
        0.05, 0.09, 0.0, -1.0, 1.0
    )
    with pytest.raises(ValueError, match="margin"):
        geometry.hole_at(0.05, 0.09, nan)
