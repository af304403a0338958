"""marblemaze from Python: mazes, the simulator and policies (compiled in Rust), for analysis.

The compiled core is the private module ``marblemaze._marblemaze``; everything public is re-exported
here. Pure-Python parts live in submodules: ``marblemaze.gym`` (a Gymnasium environment),
``marblemaze.plots`` (matplotlib figures) and ``marblemaze.recording`` (MCAP files as numpy arrays).

Units are SI (metres, seconds, radians) everywhere; ``m_to_cm`` and ``rad_to_deg`` convert for
display in the paper's units.
"""

from marblemaze._marblemaze import (
    G,
    M_PER_CM,
    Direction4,
    __version__,
    cm_to_m,
    deg_to_rad,
    m_to_cm,
    rad_to_deg,
)

__all__ = [
    "G",
    "M_PER_CM",
    "Direction4",
    "__version__",
    "cm_to_m",
    "deg_to_rad",
    "m_to_cm",
    "rad_to_deg",
]
