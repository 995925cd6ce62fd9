"""The report's coverage section: the ring of heading sectors per level (good, re-shot, missing)
as a plot, and the photo checks' verdicts and what is missing, from flight.jsonl."""

from __future__ import annotations

import html
import math
from pathlib import Path
from typing import Any

import numpy as np

from orbitscan.core.coverage import CoverageMap, coverage_map
from orbitscan.io.figures import load_pyplot

__all__ = ["coverage_from_log", "coverage_section_html", "plot_coverage_ring"]

_COLOURS = {"good": "#2a9d3f", "reshot": "#e9a23b", "missing": "#d62728"}


def coverage_from_log(records: list[dict[str, Any]]) -> CoverageMap | None:
    """The coverage map of a flight's photo checks (None: the log has none)."""
    checks = [r for r in records if r.get("kind") == "photo_check"]
    events = [r for r in records if r.get("message") == "coverage"]
    if not checks or not events:
        return None
    ev = events[-1]
    origins = [float(v) if v is not None else float("nan") for v in ev.get("origin_yaw") or []]
    return coverage_map(
        [float(r["yaw"]) for r in checks],
        [int(r["level"]) for r in checks],
        sectors=int(ev["sectors"]),
        levels_total=max(int(ev["levels"]), *(int(r["level"]) for r in checks)),
        kept=[r["action"] == "keep" for r in checks],
        origins=origins if origins and all(math.isfinite(o) for o in origins) else None,
        tolerance=float(ev.get("tolerance", 0.5)),
    )


def plot_coverage_ring(path: Path, cover: CoverageMap) -> None:
    """One ring per level (inner = first), a wedge per heading sector coloured good (a good
    photo), re-shot (a photo was put aside, a later one covers it) or missing; north up,
    headings counter-clockwise from east as the orbit turns."""
    plt = load_pyplot()

    n_levels, sectors = cover.good.shape
    fig, ax = plt.subplots(figsize=(5, 5), subplot_kw={"projection": "polar"})
    width = 2 * math.pi / sectors
    for lv in range(n_levels):
        origin = cover.origin_yaw[lv] if math.isfinite(cover.origin_yaw[lv]) else 0.0
        for k in range(sectors):
            if cover.good[lv, k] == 0:
                colour = _COLOURS["missing"]
            elif cover.reshot[lv, k]:
                colour = _COLOURS["reshot"]
            else:
                colour = _COLOURS["good"]
            ax.bar(origin + k * width, 0.8, width=width * 0.95, bottom=lv + 0.6, color=colour,
                   edgecolor="white", linewidth=0.5)  # fmt: skip
    ax.set_yticks(np.arange(n_levels) + 1.0)
    ax.set_yticklabels([f"L{lv + 1}" for lv in range(n_levels)])
    ax.set_ylim(0, n_levels + 0.5)
    ax.set_xticks(np.radians([0, 90, 180, 270]))
    ax.set_xticklabels(["E", "N", "W", "S"])
    handles = [plt.Rectangle((0, 0), 1, 1, color=c) for c in _COLOURS.values()]
    ax.legend(handles, list(_COLOURS), loc="lower left", bbox_to_anchor=(-0.15, -0.15), ncol=3)
    ax.set_title("Coverage: heading sectors per level")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90, bbox_inches="tight")
    plt.close(fig)


def coverage_section_html(records: list[dict[str, Any]], plot_name: str) -> str:
    """The section: the verdict in words, the ring, the missing sectors and the photos put
    aside with why ("" when the log has no photo checks)."""
    cover = coverage_from_log(records)
    if cover is None:
        return ""
    checks = [r for r in records if r.get("kind") == "photo_check"]
    aside = [r for r in checks if r["action"] != "keep"]
    missing = cover.missing
    step_deg = 360.0 / cover.sectors
    if not missing:
        verdict = (f"Coverage complete: every one of the {cover.sectors} heading sectors on "
                   f"{cover.good.shape[0]} level(s) has a good photo.")  # fmt: skip
    else:
        verdict = f"Coverage NOT complete: {len(missing)} sector(s) have no good photo."
    verdict += f" {len(aside)} photo(s) failed their check and were put aside."
    items = "".join(
        f"<li>level {lv}, sector {k} (heading "
        f"{_compass_deg(cover.origin_yaw[lv - 1] + math.radians(k * step_deg)):.0f} deg)</li>"
        for lv, k in missing
    )
    rows = "".join(
        f"<tr><td>{r['t_s']:.2f}</td><td>{r['level']}</td><td>{html.escape(r['action'])}</td>"
        f"<td>{html.escape('; '.join(r['reasons']))}</td></tr>"
        for r in aside
    )
    table = (
        "<table><tr><th>t (s)</th><th>level</th><th>action</th><th>why</th></tr>"
        f"{rows}</table><p>Photos put aside are in images/rejected/ (rejected.csv).</p>"
        if aside
        else ""
    )
    return (
        f"<h2>Coverage and photo checks</h2><p><b>{html.escape(verdict)}</b></p>"
        f'<figure><img src="plots/{plot_name}" alt="coverage ring"><figcaption>Heading '
        "sectors per level: good, re-shot (a photo put aside, a later one covers the sector), "
        "missing</figcaption></figure>"
        + (f"<p>Missing:</p><ul>{items}</ul>" if items else "")
        + table
    )


def _compass_deg(yaw: float) -> float:
    """ENU yaw (rad, CCW from east) as a compass heading (deg, clockwise from north)."""
    return (90.0 - math.degrees(yaw)) % 360.0
