"""What every figure module of ``report`` shares: pyplot on the non-interactive Agg backend (no display
is needed to write a PNG) and :func:`save_figure`."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def save_figure(fig, path: Path, dpi: int = 120) -> Path:
    """Lay ``fig`` out tightly, write it to ``path`` (PNG at ``dpi``) and close it; returns the path."""
    fig.tight_layout()
    # tight_layout leaves a placeholder layout engine, for which savefig draws the whole figure once more
    # before it renders; without an engine it draws once (the same pixels)
    fig.set_layout_engine(None)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


__all__ = ["plt", "save_figure"]
