"""PNG figures of a run (matplotlib, Agg backend: no display needed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from pusupu_analysis.metrics import envelope  # noqa: E402
from pusupu_common.runs import write_atomic  # noqa: E402

BRANCH_LABELS = [f"F{i}" for i in range(1, 7)]
# points drawn per line at most: a min/max envelope (every peak kept) of a longer run;
# the figures are 880 px wide, so a 10-minute run's 600 000 steps look the same with
# 4000 and take a second to draw instead of minutes and gigabytes of memory
MAX_POINTS_PER_LINE = 4000


def _line(t_s: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return envelope(t_s, y, MAX_POINTS_PER_LINE)


def save(fig, path: Path, **savefig_kwargs) -> Path:
    """``fig`` as a PNG at ``path``, whole or not at all (:func:`runs.write_atomic`), and
    closed; :class:`runs.NotWritten` when it could not be written."""
    try:
        write_atomic(path, lambda f: fig.savefig(f, format="png", dpi=110, **savefig_kwargs))
    finally:
        plt.close(fig)
    return path


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    return save(fig, path)


def position_errors(path: Path, t_s: np.ndarray, error_m: np.ndarray, title: str) -> Path:
    """Position error of each position axis over time, in mm (Wen Figs. 16, 23)."""
    fig, ax = plt.subplots(figsize=(8, 4))
    for i in range(error_m.shape[1]):
        ax.plot(*_line(t_s, error_m[:, i] * 1e3), label=f"axis {i + 1}", lw=1)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("position error [mm]")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(ncol=5, fontsize=8)
    return _save(fig, path)


def branch_forces(path: Path, t_s: np.ndarray, force_N: np.ndarray, reference_N: np.ndarray | None,
                  title: str) -> Path:
    """Branch forces over time (Dou Figs. 3-4, Wen Figs. 17, 19, 24), references dashed."""
    fig, ax = plt.subplots(figsize=(8, 4.5))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i in range(force_N.shape[1]):
        ax.plot(*_line(t_s, force_N[:, i]), color=colors[i % len(colors)], lw=1, label=BRANCH_LABELS[i])
        if reference_N is not None:
            ax.plot(*_line(t_s, reference_N[:, i]), color=colors[i % len(colors)], lw=0.8, ls="--")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("branch force [N]")
    ax.set_title(title + ("  (dashed: setpoints)" if reference_N is not None else ""))
    ax.grid(True, alpha=0.3)
    ax.legend(ncol=6, fontsize=8)
    return _save(fig, path)


def force_errors(path: Path, t_s: np.ndarray, force_N: np.ndarray, reference_N: np.ndarray, title: str) -> Path:
    """F_i - F_ref,i over time (Wen Figs. 18, 20, 26)."""
    fig, axes = plt.subplots(6, 1, figsize=(8, 9), sharex=True)
    for i, ax in enumerate(axes):
        ax.plot(*_line(t_s, force_N[:, i] - reference_N[:, i]), lw=0.8)
        ax.set_ylabel(f"{BRANCH_LABELS[i]} err [N]", fontsize=8)
        ax.grid(True, alpha=0.3)
    axes[0].set_title(title)
    axes[-1].set_xlabel("time [s]")
    return _save(fig, path)
