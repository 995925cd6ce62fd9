"""What a reconstruction looks like to a user: an HTML ``<section>`` (``colmap/report.html``)
that the run's report.html embeds between two marker comments (links relative to the run
folder)."""

from __future__ import annotations

import html
import math
from pathlib import Path

from orbitscan.io.atomic import write_text_atomic
from orbitscan.io.reconstruct.dense.viewer import model_section_html
from orbitscan.io.reconstruct.result import ReconstructionReport

__all__ = [
    "SECTION_BEGIN",
    "SECTION_END",
    "embed_in_run_report",
    "embed_saved_section",
    "section_html",
    "write_html_fragment",
]

# The run's report.html carries the reconstruction between these two comments; a later
# reconstruction replaces what is between them and leaves the rest of the page alone.
SECTION_BEGIN = "<!-- orbitscan:reconstruction -->"
SECTION_END = "<!-- /orbitscan:reconstruction -->"


def _fmt(v: float | int | None, spec: str, unit: str = "") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    return f"{v:{spec}}{unit}"


def _points_text(r: ReconstructionReport) -> str:
    """How many points, and which ones every figure counts."""
    if not r.points_mapped:
        return str(r.points)
    rule = f"seen in >= {r.min_track_length} images"
    if math.isfinite(r.max_point_error_px):
        rule += f", mean reprojection error <= {r.max_point_error_px:g} px"
    if r.min_tri_angle_deg > 0:
        rule += f", rays meeting at >= {r.min_tri_angle_deg:g}°"
    return f"{r.points} of {r.points_mapped} mapped (kept: {rule}; all figures count these)"


def write_html_fragment(path: Path, report: ReconstructionReport) -> None:
    """Write :func:`section_html` to ``path`` atomically."""
    write_text_atomic(path, section_html(report))


def embed_in_run_report(path: Path, report: ReconstructionReport) -> bool:
    """Put the reconstruction section into the run's ``report.html`` at ``path``: replace what is
    between :data:`SECTION_BEGIN` and :data:`SECTION_END` when both are there, else insert the
    delimited section before the last ``</body>`` (or at the end of a page without one).
    Everything else in the page is kept byte for byte. Returns False (and writes nothing) when
    ``path`` does not exist: a run without a flight report gets only ``colmap/report.html``."""
    path = Path(path)
    if not path.is_file():
        return False
    return _embed_block(path, section_html(report))


def _embed_block(path: Path, section: str) -> bool:
    page = path.read_text(encoding="utf-8")
    block = f"{SECTION_BEGIN}\n{section}{SECTION_END}"
    begin = page.find(SECTION_BEGIN)
    end = page.find(SECTION_END, begin + len(SECTION_BEGIN)) if begin >= 0 else -1
    if begin >= 0 and end >= 0:
        page = page[:begin] + block + page[end + len(SECTION_END) :]
    else:
        body = page.lower().rfind("</body>")
        if body >= 0:
            page = page[:body] + block + "\n" + page[body:]
        else:
            page = page + ("" if page.endswith("\n") or not page else "\n") + block + "\n"
    write_text_atomic(path, page)
    return True


def embed_saved_section(run_dir: Path) -> bool:
    """Put the saved ``colmap/report.html`` section (a reconstruction made earlier) into the
    run's ``report.html``, as :func:`embed_in_run_report` does; False when either is missing.
    The flight report calls this each time it rewrites the page."""
    run_dir = Path(run_dir)
    fragment, page_path = run_dir / "colmap" / "report.html", run_dir / "report.html"
    if not (fragment.is_file() and page_path.is_file()):
        return False
    return _embed_block(page_path, fragment.read_text(encoding="utf-8"))


def _model_rows(r: ReconstructionReport) -> list[tuple[str, str]]:
    """The table rows every report has: the model, the settings and the times."""
    return [
        ("Images registered", f"{r.images_registered} / {r.images_total}"),
        ("Models", f"{r.models} {r.model_sizes}" if r.models > 1 else str(r.models)),
        ("Mean reprojection error", _fmt(r.reprojection_error_px, ".3f", " px")),
        ("3D points", _points_text(r)),
        ("Mean track length", _fmt(r.mean_track_length, ".2f")),
        ("Camera model", r.camera_model or "—"),
        ("SIFT", "upright (level gimbal)" if r.sift_upright else "rotation invariant"),
        ("Focal (EXIF prior → final)", f"{r.focal_prior_px:.1f} → {_fmt(r.focal_px, '.1f')} px"),
        ("Matcher / pairs", f"{r.matcher} / {r.pairs}"),
        (
            "Wall time",
            f"{r.wall_s:.1f} s ("
            + ", ".join(f"{k} {v:.1f} s" for k, v in r.stage_wall_s.items())
            + ")",
        ),
        (
            "CPU time (all threads)",
            f"{r.cpu_s:.1f} s ("
            + ", ".join(f"{k} {v:.1f} s" for k, v in r.stage_cpu_s.items())
            + ")",
        ),
    ]


def _truth_rows(r: ReconstructionReport) -> list[tuple[str, str]]:
    """The table rows measured against the truth, when it was known."""
    rows: list[tuple[str, str]] = []
    if r.camera_rmse_m is not None:
        rows += [
            (
                "Camera centre RMSE",
                f"{r.camera_rmse_m * 100:.2f} cm "
                f"({_fmt(r.camera_rmse_pct_radius, '.3f')} % of {_fmt(r.orbit_radius_m, '.2f')} m radius)",
            ),
        ]
    if r.accuracy_frac_within_1cm is not None:
        tol = f"{r.tolerance_m * 100:g} cm"
        rows += [
            (
                f"Object points within {tol} of the true surface",
                f"{_fmt(100 * r.accuracy_frac_within_1cm, '.1f', ' %')} of {r.object_points}"
                + (
                    f" (before the point filter: "
                    f"{_fmt(100 * r.accuracy_frac_within_1cm_mapped, '.1f', ' %')} of "
                    f"{r.object_points_mapped})"
                    if r.accuracy_frac_within_1cm_mapped is not None
                    else ""
                ),
            ),
            (
                f"True surface within {tol} of a point",
                _fmt(100 * (r.completeness_frac or 0.0), ".1f", " %"),
            ),
            (
                "Median point error",
                _fmt((r.median_point_error_m or float("nan")) * 1000, ".1f", " mm"),
            ),
        ]
    return rows


def section_html(report: ReconstructionReport) -> str:
    """A self-contained ``<section id="reconstruction">``; image links are relative to the run
    folder (``colmap/preview.png``) so that it reads the same inside ``run_dir/report.html``."""
    r = report
    rows = _model_rows(r) + _truth_rows(r)
    body = "\n".join(
        f"    <tr><th>{html.escape(k)}</th><td>{html.escape(v)}</td></tr>" for k, v in rows
    )
    status = "complete" if r else "incomplete"
    problems = "".join(f"\n    <li>{html.escape(p)}</li>" for p in r.problems)
    advice = "".join(f"\n    <li>{html.escape(s)}</li>" for s in r.suggestions)
    parts = [
        '<section id="reconstruction">',
        f"  <h2>Reconstruction (COLMAP): {status}</h2>",
        f'  <table class="metrics">\n{body}\n  </table>',
    ]
    if problems:
        parts.append(f'  <ul class="problems">{problems}\n  </ul>')
    if advice:
        parts.append(f'  <p>What to try:</p>\n  <ul class="advice">{advice}\n  </ul>')
    if "preview" in r.outputs:
        parts.append(
            f'  <img src="{html.escape(r.outputs["preview"])}" alt="sparse cloud and cameras, '
            'oblique and top views" style="max-width:100%">'
        )
    if r.dense is not None:
        parts.append(model_section_html(r.dense))
    parts.append(
        "  <p>Files: "
        + ", ".join(
            f'<a href="{html.escape(v)}">{html.escape(k)}</a>'
            for k, v in r.outputs.items()
            if k != "run_report"  # the page this section is in
        )
        + "</p>"
    )
    parts.append("</section>\n")
    return "\n".join(parts)
