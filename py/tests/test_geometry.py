"""Board geometry and unit conversions seen from Python."""

import math

import pytest

import marblemaze as mm


def test_units_round_trip_and_paper_speeds() -> None:
    assert mm.m_to_cm(0.063) == pytest.approx(6.3)
    assert mm.cm_to_m(mm.m_to_cm(0.276)) == pytest.approx(0.276, abs=1e-15)
    assert mm.deg_to_rad(10.0) == pytest.approx(math.radians(10.0))
    assert mm.rad_to_deg(mm.deg_to_rad(10.0)) == pytest.approx(10.0)
    assert mm.G == pytest.approx(9.80665)
    assert mm.M_PER_CM == 0.01


def test_direction_frame() -> None:
    d = mm.Direction4.PosX
    assert d.unit() == (1.0, 0.0)
    assert d.left() == mm.Direction4.PosY
    assert d.right() == mm.Direction4.NegY
    assert d.reverse() == mm.Direction4.NegX
    for d in mm.Direction4.all():
        fwd, left = d.to_local((0.3, -0.7))
        assert d.to_board((fwd, left)) == pytest.approx((0.3, -0.7))
        assert d.to_local(d.unit()) == pytest.approx((1.0, 0.0))
    assert len({*mm.Direction4.all()}) == 4


def test_nearest_direction() -> None:
    assert mm.Direction4.nearest((1.0, 0.2)) == mm.Direction4.PosX
    assert mm.Direction4.nearest((0.1, -2.0)) == mm.Direction4.NegY
    assert mm.Direction4.nearest((0.0, 0.0)) is None
    assert mm.Direction4.nearest((math.nan, 1.0)) is None


def test_bad_arguments_raise() -> None:
    with pytest.raises(TypeError):
        mm.m_to_cm("one metre")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="length 2"):
        mm.Direction4.nearest((1.0,))  # type: ignore[arg-type]
