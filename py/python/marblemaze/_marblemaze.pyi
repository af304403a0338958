"""Compiled core of the `marblemaze` package: mazes, simulator and policies (Rust)."""

from typing import final

__version__: str
G: float
M_PER_CM: float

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

def m_to_cm(m: float) -> float:
    """Metres to centimetres."""

def cm_to_m(cm: float) -> float:
    """Centimetres to metres."""

def rad_to_deg(rad: float) -> float:
    """Radians to degrees."""

def deg_to_rad(deg: float) -> float:
    """Degrees to radians."""
