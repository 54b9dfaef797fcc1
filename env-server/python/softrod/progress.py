"""Progress of long training runs: one line per step of progress on stderr, the same figures as rows of a
CSV log (flushed at once, so a run killed half-way keeps its curve), and the learning curve drawn from
that CSV (matplotlib, the optional extra ``softrod[render]``).

    python -m softrod.progress run.csv --plot curve.png [--x wall_s]
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np

#: The CSV columns every trainer writes (a trainer may add its own after them).
COMMON_FIELDS = ("wall_s", "env_steps", "validation_error_mm", "best_validation_error_mm",
                 "feedforward_validation_error_mm")


class ProgressLog:
    """Writes rows of ``fields`` to ``csv_path`` (header first) and a one-line summary of each to ``stream``."""

    def __init__(self, csv_path: str | Path, fields: Sequence[str], name: str, stream: IO[str] | None = None):
        self.fields = list(fields)
        self.name = name
        self.path = Path(csv_path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "w", newline="")
        self._writer = csv.DictWriter(self._file, fieldnames=self.fields)
        self._writer.writeheader()
        self._file.flush()
        self._stream = stream if stream is not None else sys.stderr
        self._start = time.monotonic()

    def elapsed_s(self) -> float:
        """Wall time since the log was opened (s)."""
        return time.monotonic() - self._start

    def message(self, text: str) -> None:
        """A line on the progress stream only."""
        print(f"{self.name}: {text}", file=self._stream, flush=True)

    def row(self, **values: Any) -> None:
        """Writes one row (``wall_s`` filled in when missing) and prints it on one line."""
        unknown = set(values) - set(self.fields)
        if unknown:
            raise ValueError(f"{sorted(unknown)} are not columns of {self.path} ({self.fields})")
        values.setdefault("wall_s", round(self.elapsed_s(), 3))
        self._writer.writerow(values)
        self._file.flush()
        parts = []
        for k in self.fields:
            v = values.get(k)
            if v is None or v == "":
                continue
            parts.append(f"{k} {v:.3f}" if isinstance(v, float) else f"{k} {v}")
        print(f"{self.name}: " + "  ".join(parts), file=self._stream, flush=True)

    def close(self) -> None:
        """Closes the CSV file; closing twice is fine."""
        if not self._file.closed:
            self._file.close()

    def __enter__(self) -> "ProgressLog":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def read_csv(path: str | Path) -> dict[str, list[float]]:
    """The numeric columns of a progress CSV (empty cells as NaN)."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise ValueError(f"{path} has no rows")
    out: dict[str, list[float]] = {}
    for k in rows[0]:
        try:
            out[k] = [float(r[k]) if r[k] not in ("", None) else math.nan for r in rows]
        except ValueError:
            continue  # a text column
    return out


def plot_learning_curve(csv_path: str | Path, out: str | Path, x: str = "wall_s", title: str | None = None,
                        extra: Sequence[str] = ()) -> None:
    """Draws the validation error (and its best so far) against ``x`` from a progress CSV, the feedforward's
    validation error as a dashed line; ``extra`` columns (e.g. ``episode_reward``) go on a second axis."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError as e:
        raise RuntimeError("--plot needs matplotlib: pip install 'softrod[render]' (or pip install "
                           "matplotlib)") from e
    data = read_csv(csv_path)
    if x not in data:
        raise ValueError(f"{csv_path} has no column {x!r} (it has {sorted(data)})")
    xs = np.asarray(data[x])

    def series(axis, name: str, *style, **kw) -> None:
        if name in data:  # rows without a value (e.g. between two validations) are skipped, not gaps
            ys = np.asarray(data[name])
            keep = np.isfinite(ys) & np.isfinite(xs)
            if keep.any():
                axis.plot(xs[keep], ys[keep], *style, **kw)

    fig = Figure(figsize=(7, 4), dpi=120)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    series(ax, "episode_error_mm", "-", lw=0.8, color="tab:blue", alpha=0.35,
           label="training episodes' error (with exploration)")
    series(ax, "validation_error_mm", "o-", ms=3, lw=1, color="tab:blue", label="validation error of the policy")
    series(ax, "best_validation_error_mm", "-", lw=2, color="tab:green", label="best so far (saved)")
    ff = [v for v in data.get("feedforward_validation_error_mm", []) if not math.isnan(v)]
    if ff:
        ax.axhline(ff[0], ls="--", color="0.4", label=f"feedforward alone ({ff[0]:.3f} mm)")
    ax.set_xlabel({"wall_s": "wall time (s)", "env_steps": "environment steps"}.get(x, x))
    ax.set_ylabel("mean linkage error (mm)")
    ax.grid(alpha=0.3)
    lines, labels = ax.get_legend_handles_labels()
    if extra:
        ax2 = ax.twinx()
        for k, color in zip(extra, ("tab:orange", "tab:purple", "tab:brown")):
            series(ax2, k, "-", lw=1, color=color, alpha=0.8, label=k.replace("_", " ") + " (right axis)")
        ax2.set_ylabel(", ".join(extra).replace("_", " "))
        l2, lab2 = ax2.get_legend_handles_labels()
        lines, labels = lines + l2, labels + lab2
    ax.legend(lines, labels, fontsize=7, loc="best")
    ax.set_title(title or Path(csv_path).stem, fontsize=10)
    fig.tight_layout()
    fig.savefig(out)


def main(argv: Sequence[str] | None = None) -> int:
    """Draws the learning curve of a progress CSV."""
    p = argparse.ArgumentParser(prog="python -m softrod.progress", description=main.__doc__)
    p.add_argument("csv")
    p.add_argument("--plot", required=True, help="image file to write (PNG)")
    p.add_argument("--x", default="wall_s", help="column on the x axis (wall_s, env_steps, generation ...)")
    p.add_argument("--title", default=None)
    p.add_argument("--extra", default="", help="comma-separated columns for a second y axis")
    a = p.parse_args(argv)
    try:
        plot_learning_curve(a.csv, a.plot, a.x, a.title, [e for e in a.extra.split(",") if e])
    except (OSError, ValueError, RuntimeError) as e:
        print(f"softrod.progress: error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
