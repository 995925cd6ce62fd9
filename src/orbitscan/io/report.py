"""report.html and plots/*.png of a flight, from its flight.jsonl and summary: a table of the
summary, the figures of :mod:`orbitscan.io.flight_plots` with their captions, and a note on how
the errors are measured."""

from __future__ import annotations

import html
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from orbitscan.io.coverage_report import (
    coverage_from_log,
    coverage_section_html,
    plot_coverage_ring,
)
from orbitscan.io.flight_plots import (
    FlightRecords,
    MarkerReference,
    marker_reference,
    plot_errors,
    plot_loops,
    plot_top_view,
)
from orbitscan.io.flightlog import read_flight_log

__all__ = ["FIGURES", "REPORT_CSS", "write_report"]

_Plot = Callable[[Path, FlightRecords, MarkerReference | None], None]

# (file in plots/, caption, how to draw it), in page order.
FIGURES: tuple[tuple[str, str, _Plot], ...] = (
    (
        "top_view.png",
        "Top view: flown path, photos, marker ring, intended orbit",
        plot_top_view,
    ),
    (
        "errors.png",
        "Distance and heading error over time. The estimate is the distance to the local "
        "circle through the nearest balls, the truth the distance to the spline through all "
        "of them: between two balls (about 2 m apart on the default ring) the two curves "
        "differ by a few centimetres, and the telemetry height's bias (a few centimetres, "
        "wandering) scales every ground distance by bias / height",
        plot_errors,
    ),
    (
        "loops.png",
        "Corrections per shot and time per loop",
        lambda path, recs, ref: plot_loops(path, recs),
    ),
)

# The report page's CSS; the campaign report starts from it, so the two pages look alike.
REPORT_CSS = (
    "body{font-family:sans-serif;max-width:60em;margin:2em auto}"
    "table{border-collapse:collapse}th,td{padding:2px 10px;border-bottom:1px solid #ddd;"
    "text-align:left}img{max-width:100%}"
)
_METHOD_NOTE = (
    "<p>Errors are measured from the simulator's ground truth against the intended orbit "
    "(the closed spline through the true markers offset by the start distance); see "
    "orbitscan.core.orbit_metrics for the exact definitions.</p>"
)


def write_report(
    run_dir: Path, *, scene: Any = None, summary: dict[str, Any] | None = None
) -> Path:
    """Write ``plots/*.png`` and ``report.html`` into ``run_dir``; returns the HTML path.

    ``summary`` defaults to the last ``summary`` event of the log; ``scene`` (with
    ``markers_in_world()`` and ``object_centre_in_world``) adds the markers, the intended orbit
    and the true errors."""
    run_dir = Path(run_dir)
    records = read_flight_log(run_dir / "flight.jsonl")
    if summary is None:
        summaries = [r for r in records if r.get("message") == "summary"]
        summary = summaries[-1] if summaries else {}
    plots = run_dir / "plots"
    plots.mkdir(parents=True, exist_ok=True)
    recs = FlightRecords.of(records)
    ref = marker_reference(scene, summary)
    for name, _, plot in FIGURES:
        plot(plots / name, recs, ref)
    cover = coverage_from_log(records)
    coverage_html = ""
    if cover is not None:
        plot_coverage_ring(plots / _COVERAGE_PLOT, cover)
        coverage_html = coverage_section_html(records, _COVERAGE_PLOT)
    out = run_dir / "report.html"
    out.write_text(page_html(run_dir.name, summary, coverage_html), encoding="utf-8")
    from orbitscan.io.reconstruct.section import embed_saved_section

    embed_saved_section(run_dir)  # a reconstruction made before keeps its section (issue 19)
    return out


_COVERAGE_PLOT = "coverage.png"


def page_html(title: str, summary: dict[str, Any], coverage_html: str = "") -> str:
    """The flight report page: the summary as a table, the coverage section (ring and photo
    checks, io/coverage_report.py), then every figure of :data:`FIGURES` (linked as
    ``plots/<name>``) with its caption."""
    rows = "".join(
        f"<tr><th>{html.escape(str(k))}</th><td>{html.escape(_fmt(v))}</td></tr>"
        for k, v in summary.items()
    )
    imgs = "".join(
        f'<figure><img src="plots/{name}" alt="{html.escape(cap)}"><figcaption>{html.escape(cap)}'
        "</figcaption></figure>"
        for name, cap, _ in FIGURES
    )
    return (
        "<!doctype html><html><head><meta charset='utf-8'><title>orbitscan flight report</title>"
        f"<style>{REPORT_CSS}</style></head><body>"
        f"<h1>Flight report: {html.escape(title)}</h1>"
        f"<table>{rows}</table>{coverage_html}{imgs}"
        f"{_METHOD_NOTE}</body></html>"
    )


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return "nan" if not math.isfinite(v) else f"{v:.4g}"
    return str(v)
