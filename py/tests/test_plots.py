"""Plots are written as non-empty PNGs, and refuse bad input."""

import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from matplotlib.figure import Figure
from matplotlib.image import imread

import marblemaze as mm
from marblemaze import plots

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def is_png_with_content(path: Path) -> bool:
    data = path.read_bytes()
    img = imread(path)
    return data.startswith(PNG_MAGIC) and img.ndim == 3 and float(img[:, :, :3].std()) > 0.01


def test_learning_curves_png(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    games = np.arange(1, 501)
    lg = 200 * np.exp(-games / 150)[None, :] + 40 + rng.normal(0, 10, size=(30, 500))
    ll = 200 * np.exp(-games / 400)[None, :] + 60 + rng.normal(0, 10, size=(30, 500))
    out = plots.learning_curves(
        {"LFO-Local, LFP-Global": lg, "LFO-Local, LFP-Local": ll}, tmp_path / "fig8.png", practice_starts=101
    )
    assert out == tmp_path / "fig8.png"
    assert is_png_with_content(out)
    single = plots.learning_curves({"robot": lg[0]}, tmp_path / "sub" / "fig5.png", title="Fig. 5")
    assert is_png_with_content(single)


def test_learning_curves_bad_input(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="no curves"):
        plots.learning_curves({}, tmp_path / "x.png")
    with pytest.raises(ValueError, match="expected shape"):
        plots.learning_curves({"a": np.zeros((2, 3, 4))}, tmp_path / "x.png")
    with pytest.raises(ValueError, match="game numbers"):
        plots.learning_curves({"a": np.zeros((2, 3))}, tmp_path / "x.png", games=[1, 2])
    assert not (tmp_path / "x.png").exists()


def test_marble_path_png(tmp_path: Path) -> None:
    sim = mm.Simulator("A", seed=2)
    for _ in range(120):
        sim.step((0.0, -0.08))
    for _ in range(120):
        sim.step((0.08, 0.0))
    r = sim.result()
    out = plots.marble_path(sim.maze, r.trajectory, tmp_path / "fig6.png", title="one game")
    assert is_png_with_content(out)
    out2 = plots.marble_path(sim.maze, r.trajectory, tmp_path / "fig6_obs.png", observed=True)
    assert is_png_with_content(out2)
    with pytest.raises(KeyError, match="trajectory needs arrays"):
        plots.marble_path(sim.maze, {"time": np.zeros(3)}, tmp_path / "bad.png")


def test_wall_polygon() -> None:
    corners = plots.wall_polygon([0.0, 0.0, 0.1, 0.0, 0.01])
    np.testing.assert_allclose(corners, [[0, 0.005], [0.1, 0.005], [0.1, -0.005], [0, -0.005]], atol=1e-12)
    with pytest.raises(ValueError, match="zero length"):
        plots.wall_polygon([0.1, 0.1, 0.1, 0.1, 0.005])


def test_a_failed_save_leaves_the_old_png_and_no_temporary(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "fig8.png"
    plots.learning_curves({"a": np.arange(1.0, 6.0)}, out)
    old = out.read_bytes()

    def disk_full(self: Figure, fname: Any, *args: Any, **kwargs: Any) -> None:
        # A few bytes written, then the disk is full.
        if hasattr(fname, "write"):
            fname.write(PNG_MAGIC + b"partial")
        else:
            Path(fname).write_bytes(PNG_MAGIC + b"partial")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(Figure, "savefig", disk_full)
    with pytest.raises(OSError, match="No space left"):
        plots.learning_curves({"a": np.arange(2.0, 7.0)}, out)
    with pytest.raises(OSError, match="No space left"):
        plots.marble_path(mm.Maze.builtin("tutorial"), {"x": [0.05], "y": [0.09]}, out)
    assert out.read_bytes() == old
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig8.png"]


def test_a_saved_png_replaces_the_old_one_with_the_usual_permissions(tmp_path: Path) -> None:
    out = tmp_path / "fig8.png"
    out.write_bytes(b"an old figure")
    plots.learning_curves({"a": np.arange(1.0, 6.0)}, out)
    assert is_png_with_content(out)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig8.png"]
    umask = os.umask(0o022)
    os.umask(umask)
    assert out.stat().st_mode & 0o777 == 0o666 & ~umask
