"""Learning curves from the CSV scalars a run leaves (the paper's Figure 4 style)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure


def read_scalar_csv(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """torchrl's CSVLogger rows are ``step,value`` without a header."""
    if not path.exists() or path.stat().st_size == 0:
        return np.zeros(0), np.zeros(0)
    data = np.loadtxt(path, delimiter=",", ndmin=2)
    return data[:, 0], data[:, 1]


def moving_average(values: np.ndarray, window: int) -> np.ndarray:
    """Trailing mean over up to ``window`` values (shorter at the start, like the paper's curves)."""
    if values.size == 0:
        return values
    sums = np.cumsum(np.insert(values, 0, 0.0))
    idx = np.arange(1, values.size + 1)
    start = np.maximum(idx - window, 0)
    return (sums[idx] - sums[start]) / (idx - start)


def default_window(num_episodes: int) -> int:
    return int(max(1, min(100, num_episodes // 10)))


def plot_learning_curve(csv_path: Path, png_path: Path, title: str = "") -> Path:
    episodes, rewards = read_scalar_csv(csv_path)
    window = default_window(rewards.size)
    fig = Figure(figsize=(6, 3.5), dpi=120)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.plot(episodes, rewards, color="tab:gray", alpha=0.25, linewidth=0.6, label="episode reward")
    ax.plot(
        episodes,
        moving_average(rewards, window),
        color="tab:blue",
        label=f"moving average ({window} episodes)",
    )
    ax.set_xlabel("training episode")
    ax.set_ylabel("episode reward")
    ax.legend(loc="lower right", fontsize=8)
    if title:
        ax.set_title(title)
    fig.savefig(png_path, bbox_inches="tight")
    return png_path
