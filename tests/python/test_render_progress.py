"""The trainers' progress: train_es.py prints a line and writes a CSV row per generation (the figures it
validated), and ``--plot`` / ``python -m softrod.progress`` draw the learning curve from that CSV."""

import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import require_served

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "env-server" / "python" / "examples"
GRAVCOMP = "softrod/GravComp-v1"


def test_train_es_logs_every_generation_and_plots(server, tmp_path):
    pytest.importorskip("matplotlib", reason="matplotlib is not installed (the optional extra softrod[render])")
    from matplotlib.image import imread

    require_served(server, GRAVCOMP)
    out, plot = tmp_path / "es.npz", tmp_path / "es.png"
    run = subprocess.run([sys.executable, str(EXAMPLES / "train_es.py"), "--task", GRAVCOMP, "--out", str(out),
                          "--connect", server.connect, "--config", '{"episode_s": 0.2}', "--pairs", "2",
                          "--episodes", "1", "--validation-episodes", "2", "--max-generations", "3",
                          "--plot", str(plot)], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    rows = list(csv.DictReader(open(out.with_suffix(".csv"))))
    assert [int(r["generation"]) for r in rows] == [0, 1, 2, 3]
    ff = float(rows[0]["feedforward_validation_error_mm"])
    assert float(rows[0]["validation_error_mm"]) == ff > 0  # generation 0 is the zero residual
    walls = [float(r["wall_s"]) for r in rows]
    assert walls == sorted(walls)
    # The steps count every env of every generation: 2 pairs x 2 candidates x 1 episode + 2 validation envs.
    assert [int(r["env_steps"]) for r in rows] == [6 * 20 * (g + 1) for g in range(4)]
    best = [float(r["best_validation_error_mm"]) for r in rows]
    vals = [float(r["validation_error_mm"]) for r in rows]
    assert best == [min(vals[: k + 1]) for k in range(4)]
    progress_lines = [line for line in run.stderr.splitlines() if "validation_error_mm" in line]
    assert len(progress_lines) == 4, run.stderr  # one line per row, on stderr
    image = imread(plot)
    assert image.ndim == 3 and image.shape[0] > 100 and np.std(image[..., :3]) > 0.01
    again = tmp_path / "again.png"
    redraw = subprocess.run([sys.executable, "-m", "softrod.progress", str(out.with_suffix(".csv")), "--plot",
                             str(again), "--x", "generation"], capture_output=True, text=True, timeout=120)
    assert redraw.returncode == 0, redraw.stderr
    assert imread(again).shape == image.shape


def test_progress_plot_of_a_bad_log_says_why(tmp_path):
    empty = tmp_path / "empty.csv"
    empty.write_text("wall_s,validation_error_mm\n")
    run = subprocess.run([sys.executable, "-m", "softrod.progress", str(empty), "--plot", str(tmp_path / "x.png")],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 2 and "has no rows" in run.stderr
