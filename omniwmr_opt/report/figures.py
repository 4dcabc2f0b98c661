"""What every figure module of ``report`` shares: pyplot on the non-interactive Agg backend (no display
is needed to write a PNG) and :func:`save_figure`."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def save_figure(fig, path: Path) -> Path:
    """Lay ``fig`` out tightly, write it to ``path`` (PNG, 120 dpi) and close it; returns the path."""
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


__all__ = ["plt", "save_figure"]
