"""The plots of a campaign report (``plots/*.png``): the distribution of each metric per level
of one factor, and the factors' main effects."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.campaign_stats import Level, LevelEffect, sorted_levels
from orbitscan.io.figures import load_pyplot, save_figure

__all__ = ["Response", "plot_level_distributions", "plot_main_effects"]


@dataclass(frozen=True, kw_only=True, slots=True)
class Response:
    """One measured quantity of the missions: its label (with unit) and value per row."""

    label: str
    values: NDArray[np.float64]


def level_text(level: Level) -> str:
    """A level as the report prints it (``6`` rather than ``6.0``)."""
    return f"{level:g}" if isinstance(level, float) else str(level)


def plot_level_distributions(
    path: Path,
    factor: str,
    levels: Sequence[Level],
    responses: Sequence[Response],
    failed: NDArray[np.bool_],
) -> None:
    """One panel per response: a box per level of ``factor`` (median, quartiles, whiskers at
    1.5 IQR) with every mission drawn over it, a dot if it succeeded, a red cross if it
    ``failed`` (bool per row); NaN values (a mission that did not measure it) are left out."""
    order = sorted_levels(list(levels))
    lv = np.array(levels, dtype=object)
    failed = np.asarray(failed, bool)
    plt = load_pyplot()
    fig, axes = plt.subplots(1, len(responses), figsize=(3.6 * len(responses), 3.4), squeeze=False)
    rng = np.random.default_rng(0)  # the dots' sideways jitter only, the same on every page
    for ax, resp in zip(axes[0], responses, strict=True):
        pos = np.arange(1, len(order) + 1)
        drawn = []
        for p, level in zip(pos, order, strict=True):
            pick = (lv == level) & np.isfinite(resp.values)
            if pick.any():
                drawn.append((p, resp.values[pick], failed[pick]))
        if drawn:
            ax.boxplot(
                [v for _, v, _ in drawn],
                positions=[p for p, _, _ in drawn],
                widths=0.5,
                showfliers=False,
            )
            for p, v, bad in drawn:
                x = p + rng.uniform(-0.15, 0.15, len(v))
                ax.plot(x[~bad], v[~bad], ".", ms=3, alpha=0.5, color="tab:blue")
                ax.plot(x[bad], v[bad], "x", ms=5, color="tab:red")
        ax.set_xticks(pos, [level_text(x) for x in order], rotation=30 if len(order) > 4 else 0)
        ax.set_xlim(0.4, len(order) + 0.6)
        ax.set_xlabel(factor)
        ax.set_ylabel(resp.label)
        ax.grid(alpha=0.3, axis="y")
    save_figure(fig, path)


def plot_main_effects(
    path: Path, effects: Sequence[tuple[str, Sequence[tuple[str, Sequence[LevelEffect]]]]]
) -> None:
    """A grid of bars: a row per response, a column per factor, each bar a level's mean
    minus the grand mean (``effects``: (response label, [(factor, its level effects)]))."""
    rows = len(effects)
    cols = max(len(per_factor) for _, per_factor in effects)
    plt = load_pyplot()
    fig, axes = plt.subplots(
        rows, cols, figsize=(2.8 * cols, 2.4 * rows), squeeze=False, sharey="row"
    )
    for r, (label, per_factor) in enumerate(effects):
        for c in range(cols):
            ax = axes[r][c]
            if c >= len(per_factor):
                ax.set_visible(False)
                continue
            factor, level_effects = per_factor[c]
            x = np.arange(len(level_effects))
            y = np.array([e.effect for e in level_effects])
            ax.bar(x, np.nan_to_num(y), color="tab:blue")
            ax.axhline(0.0, color="k", lw=0.8)
            ax.set_xticks(x, [level_text(e.level) for e in level_effects], fontsize=7)
            if r == rows - 1:
                ax.set_xlabel(factor)
            if c == 0:
                ax.set_ylabel(f"{label}\nminus grand mean", fontsize=8)
            ax.grid(alpha=0.3, axis="y")
    save_figure(fig, path)
