"""The one way the reports draw: ``matplotlib.pyplot`` on the Agg backend, loaded on first use.

Every plot module of io/ (flight, coverage, campaign, tracking, avoidance, marker layout, the
reconstruction preview) takes pyplot from :func:`load_pyplot`, so that a verb drawing no plot
never imports matplotlib and no module selects a display backend, and writes its PNGs at the
reports' resolution through :func:`save_figure`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

__all__ = ["REPORT_DPI", "load_pyplot", "save_figure"]

REPORT_DPI = 110  # dots per inch of every report PNG


def load_pyplot() -> Any:
    """``matplotlib.pyplot`` on the Agg backend (files only, no display)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig: Any, path: Path, *, tight: bool = True) -> None:
    """Lay ``fig`` out (unless it lays itself out: ``tight=False``), write it to ``path`` as a
    PNG at :data:`REPORT_DPI`, and close it."""
    if tight:
        fig.tight_layout()
    fig.savefig(path, dpi=REPORT_DPI)
    load_pyplot().close(fig)
