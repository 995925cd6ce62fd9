"""The report's coverage section from flight.jsonl records (no flight)."""

from __future__ import annotations

import math

from orbitscan.io.coverage_report import (
    coverage_from_log,
    coverage_section_html,
    plot_coverage_ring,
)


def records(kept_all: bool) -> list[dict]:
    step = 2 * math.pi / 8
    out = []
    for k in range(8):
        action = "keep" if kept_all or k != 3 else "mark"
        out.append({"kind": "photo_check", "t_s": float(k), "level": 1, "yaw": k * step,
                    "action": action, "reasons": [] if action == "keep" else ["blur"]})  # fmt: skip
    out.append({"kind": "event", "message": "coverage", "sectors": 8, "levels": 1,
                "origin_yaw": [0.0], "tolerance": 0.5})  # fmt: skip
    return out


def test_the_section_says_what_is_missing_and_why(tmp_path):
    recs = records(kept_all=False)
    cover = coverage_from_log(recs)
    assert cover is not None and cover.missing == ((1, 3),)
    html = coverage_section_html(recs, "coverage.png")
    assert "NOT complete" in html and "level 1, sector 3" in html and "blur" in html
    plot_coverage_ring(tmp_path / "coverage.png", cover)
    assert (tmp_path / "coverage.png").stat().st_size > 1000
    ok = coverage_section_html(records(kept_all=True), "coverage.png")
    assert "Coverage complete" in ok and "Missing" not in ok
    assert coverage_from_log([r for r in recs if r["kind"] == "event"]) is None
