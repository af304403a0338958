"""The paper's experiments from Python: a tiny schedule, its games as a DataFrame, a learning plot."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import marblemaze as mm
from marblemaze import plots


def test_tiny_fig8_schedule(tmp_path: Path) -> None:
    rows = mm.run_experiment(
        "fig8", conditions=["LG", "LL"], trials=2, games=3, practice_from=2, teacher_games=2, drawn_games=1, seed=5
    )
    df = pd.DataFrame(rows)
    assert len(df) == 2 * 2 * 3
    assert set(df["condition"]) == {"LG", "LL"}
    assert sorted(set(df["game"])) == [1, 2, 3]
    assert df.loc[df["game"] == 1, "practice"].eq(False).all()
    assert df.loc[df["game"] >= 2, "practice"].all()
    assert (df["time_s"] > 0).all() and df["time_s"].dtype == np.float64
    assert df["failures"].dtype == np.uint32
    again = pd.DataFrame(
        mm.run_experiment(
            "fig8", conditions=["LG", "LL"], trials=2, games=3, practice_from=2, teacher_games=2, drawn_games=1, seed=5
        )
    )
    pd.testing.assert_frame_equal(df.sort_values(["condition", "trial", "game"]).reset_index(drop=True),
                                  again.sort_values(["condition", "trial", "game"]).reset_index(drop=True))
    curves = {
        c: g.pivot(index="trial", columns="game", values="time_s").to_numpy() for c, g in df.groupby("condition")
    }
    out = plots.learning_curves(curves, tmp_path / "fig8.png", practice_starts=2)
    assert out.stat().st_size > 1000


def test_bad_schedules() -> None:
    with pytest.raises(ValueError, match="figure `fig7`"):
        mm.run_experiment("fig7")
    with pytest.raises(ValueError, match="condition `XY`"):
        mm.run_experiment("fig8", conditions=["XY"])
    with pytest.raises(ValueError, match="drawn_games"):
        mm.run_experiment("fig8", trials=1, games=1, teacher_games=2, drawn_games=5)
    with pytest.raises(ValueError, match="GG cannot play"):
        mm.run_experiment("fig8", conditions=["GG"], play_maze="B", trials=1, games=1)
