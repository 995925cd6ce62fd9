"""The campaign report from results tables built here with known answers: the verdict states
the counts and the Wilson interval (checked against published values), the main effects of an
additive design come back exactly, every failure is listed with its replay command, the
reconstruction rows get their section, the page is offline, and bad input is one clear error."""

from __future__ import annotations

import html
import itertools
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from PIL import Image

from orbitscan.core.campaign_stats import (
    main_effects,
    nan_percentile,
    success_rate,
    wilson_interval,
)
from orbitscan.io.campaign_report import write_campaign_report
from orbitscan.io.campaign_results import write_rows


def mission_row(i: int, **over: Any) -> dict[str, Any]:
    row: dict[str, Any] = {
        "mission_id": f"t-{i:04d}",
        "campaign": "test_campaign",
        "index": i,
        "kind": "mission",
        "factor.controller": "servo",
        "factor.wind_m_s": 0.0,
        "seed": i,
        "ok": True,
        "land_reason": "round complete",
        "error": "",
        "metric.radial_error_rms_pct": 1.0,
        "metric.heading_error_rms_deg": 0.5,
        "metric.seconds_per_image": 3.0,
        "metric.images": 48.0,
        "wall_s": 30.0,
        "cpu_s": 28.0,
        "attempts": 1,
        "code_version": "abc1234",
        "replay": f"orbitscan fly --controller servo --seed {i}",
    }
    row.update(over)
    return row


def write_table(path: Path, rows: list[dict[str, Any]]) -> Path:
    """The rows as the engine's results table (a column a row does not have is null there)."""
    return write_rows(path, rows)


def reconstruct_row(i: int, **over: Any) -> dict[str, Any]:
    row = {k: v for k, v in mission_row(i).items() if not k.startswith(("metric.", "factor."))}
    row.update(
        kind="reconstruct", land_reason="", seed=-1, replay=f"orbitscan reconstruct runs/t-{i:04d}"
    )
    row.update(over)
    return row


TAB_RED = (214, 39, 40)  # a failed mission's cross in the distribution plots


def red_pixels(png: Path) -> int:
    with Image.open(png) as im:
        rgb = np.asarray(im.convert("RGB")).astype(int)
    return int((np.abs(rgb - np.array(TAB_RED)).sum(axis=2) < 30).sum())


def page_text(page: Path) -> str:
    """The page's visible text, tags dropped and entities decoded."""
    body = page.read_text(encoding="utf-8").split("</style>", 1)[1]
    return html.unescape(re.sub(r"\s+", " ", re.sub(r"<[^>]+>", " ", body)))


# ---- the statistics -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("k", "n", "low", "high"),
    [  # Newcombe (1998), Stat. Med. 17:857, table I, method 3 (Wilson score, no correction)
        (81, 263, 0.2553, 0.3662),
        (15, 148, 0.0624, 0.1605),
        (0, 20, 0.0, 0.1611),
        (1, 29, 0.0061, 0.1718),
    ],
)
def test_wilson_interval_matches_published_values(k: int, n: int, low: float, high: float) -> None:
    lo, hi = wilson_interval(k, n)
    assert lo == pytest.approx(low, abs=6e-5)
    assert hi == pytest.approx(high, abs=6e-5)


def test_wilson_interval_is_symmetric_and_refuses_nonsense() -> None:
    lo, hi = wilson_interval(3, 10)
    lo2, hi2 = wilson_interval(7, 10)
    assert (lo, hi) == pytest.approx((1 - hi2, 1 - lo2))
    assert wilson_interval(10, 10)[1] == 1.0 and wilson_interval(10, 10)[0] < 1.0
    for bad in [(1, 0), (-1, 5), (6, 5)]:
        with pytest.raises(ValueError, match="accepted"):
            wilson_interval(*bad)
    with pytest.raises(ValueError, match="confidence"):
        wilson_interval(1, 2, confidence=1.0)
    assert math.isnan(success_rate([]).rate)


def test_main_effects_of_an_additive_design_come_back_exactly() -> None:
    # full factorial 3 x 2, two replicates: y = 10 + a_i + b_j (effects sum to zero)
    a = {"low": -2.0, "mid": 0.5, "high": 1.5}
    b = {"x": 0.25, "y": -0.25}
    la, lb, y = [], [], []
    for (ka, va), (kb, vb), _ in itertools.product(a.items(), b.items(), range(2)):
        la.append(ka)
        lb.append(kb)
        y.append(10.0 + va + vb)
    got_a = {e.level: e.effect for e in main_effects(la, y)}
    got_b = {e.level: e.effect for e in main_effects(lb, y)}
    assert got_a == pytest.approx(a)
    assert got_b == pytest.approx(b)
    # numeric levels sort by value, a NaN response is left out of both means
    effects = main_effects([2.0, 10.0, 2.0, 10.0], [1.0, 3.0, float("nan"), 5.0])
    assert [e.level for e in effects] == [2.0, 10.0]
    assert [e.n for e in effects] == [1, 2]
    assert [e.effect for e in effects] == pytest.approx([1.0 - 3.0, 4.0 - 3.0])
    assert math.isnan(nan_percentile([float("nan")], 50))


# ---- the page -------------------------------------------------------------------------------


def designed_rows() -> list[dict[str, Any]]:
    """2 controllers x 3 winds x 4 seeds; the radial error is 1 % + 0.5 % per m/s of wind
    (+0.3 % for the paper loop); at 6 m/s the paper loop fails on seeds 0 and 1 (one of them
    with an error), everything else succeeds."""
    rows = []
    for ctl, wind, seed in itertools.product(["servo", "paper"], [0.0, 3.0, 6.0], range(4)):
        i = len(rows)
        failed = ctl == "paper" and wind == 6.0 and seed < 2
        rows.append(
            mission_row(
                i,
                **{
                    "factor.controller": ctl,
                    "factor.wind_m_s": wind,
                    "seed": seed,
                    "ok": not failed,
                    "land_reason": "markers lost" if failed else "round complete",
                    "error": "VehicleError: link lost" if failed and seed == 1 else "",
                    "metric.radial_error_rms_pct": 1.0
                    + 0.5 * wind
                    + (0.3 if ctl == "paper" else 0),
                    "replay": f"orbitscan fly --controller {ctl} --scene 'my scene.toml' "
                    f"--seed {seed}",
                    "attempts": 2 if i == 5 else 1,
                },
            )
        )
    return rows


def test_page_leads_with_the_verdict_and_writes_its_plots(tmp_path: Path) -> None:
    results = write_table(tmp_path / "results.parquet", designed_rows())
    page = write_campaign_report(results, tmp_path / "report")
    assert page == tmp_path / "report" / "report.html"
    text = page_text(page)
    verdict = re.search(r'<p class="verdict">(.*?)</p>', page.read_text("utf-8"))
    assert verdict is not None
    v = html.unescape(verdict.group(1))
    # 22 of 24; Wilson 95 %: 0.7417-0.9768 (by the formula, as the published values above)
    lo, hi = wilson_interval(22, 24)
    assert f"24 missions: 22 of 24 (91.7 %, 95 % CI {100 * lo:.1f}–{100 * hi:.1f} %)" in v
    assert (round(100 * lo, 1), round(100 * hi, 1)) == (74.2, 97.7)
    # the worst level: both failures are at 6 m/s and with the paper loop; paper at 6 m/s is
    # 2 of 8 failed for each factor, so the tie goes to the larger mean radial error (wind 6)
    assert "Worst factor level: wind_m_s = 6, 6 of 8 (75.0 %" in v
    assert "2 failures" in v
    assert text.index("24 missions") < text.index("Per factor level")
    assert "Code version abc1234" in v
    # per-level table: the paper loop's success and its radial p50
    assert "paper 10 of 12 (83.3 %" in text
    # and a table per controller: the paper loop alone at 6 m/s is 2 of 4
    paper = text[text.index("Per factor level, controller = paper") :]
    assert paper.startswith("Per factor level, controller = paper factor level succeeded")
    assert "all 10 of 12 (83.3 %" in paper and "wind_m_s 6 2 of 4 (50.0 %" in paper
    servo = text[text.index("Per factor level, controller = servo") :]
    assert "wind_m_s 6 4 of 4 (100.0 %" in servo
    plots = tmp_path / "report" / "plots"
    srcs = re.findall(r'<img src="([^"]+)"', page.read_text("utf-8"))
    assert sorted(Path(s).name for s in srcs) == [
        "distribution_controller.png",
        "distribution_wind_m_s.png",
        "main_effects.png",
    ]
    for s in srcs:
        with Image.open(page.parent / s) as im:
            assert im.size[0] > 300 and len(np.unique(np.asarray(im.convert("L")))) > 10
    assert sorted(p.name for p in plots.iterdir()) == sorted(Path(s).name for s in srcs)
    assert red_pixels(plots / "distribution_controller.png") > 20  # the 2 failures' crosses
    # offline: nothing fetched, no scripts
    raw = page.read_text("utf-8")
    assert "http://" not in raw and "https://" not in raw and "<script" not in raw
    md = (tmp_path / "report" / "tables.md").read_text("utf-8")
    assert "| wind_m_s | 6 | 6 / 8 | 75.0 % " in md
    assert (
        "## Per factor level, controller = paper" in md and "| wind_m_s | 6 | 2 / 4 | 50.0 % " in md
    )


def test_main_effects_table_on_the_page(tmp_path: Path) -> None:
    rows = designed_rows()
    page = write_campaign_report(write_table(tmp_path / "r.parquet", rows), tmp_path / "out")
    text = page_text(page)
    # radial error = 1 + 0.5 wind + 0.3 paper: grand mean 2.65, wind effects -1.5, 0, +1.5,
    # controller effects -0.15 (servo), +0.15 (paper); success: 22/24 overall, wind 6 has
    # 6/8 = 75 %: effect 75 - 91.67 = -16.7 points
    assert re.search(r"grand mean 24 91\.7 2\.65 ", text)
    assert re.search(r"wind_m_s 0 8 \+8\.33 -1\.5 ", text)
    assert re.search(r"wind_m_s 6 8 -16\.7 \+1\.5 ", text)
    assert re.search(r"controller paper 12 -8\.33 \+0\.15 ", text)
    assert re.search(r"controller servo 12 \+8\.33 -0\.15 ", text)


def test_every_failure_is_listed_with_its_replay_command(tmp_path: Path) -> None:
    rows = designed_rows()
    page = write_campaign_report(write_table(tmp_path / "r.parquet", rows), tmp_path / "out")
    raw = page.read_text("utf-8")
    commands = [html.unescape(c) for c in re.findall(r'<pre class="cmd">(.*?)</pre>', raw)]
    failed = [r for r in rows if not r["ok"]]
    assert commands == [r["replay"] for r in failed]
    assert "orbitscan fly --controller paper --scene 'my scene.toml' --seed 1" in commands
    text = page_text(page)
    assert "Failures (2)" in text
    for r in failed:
        assert r["mission_id"] in text
    assert "land reason: markers lost" in text
    assert "error: VehicleError: link lost" in text
    assert text.count("error: ") == 1  # the failure without an error says none


def test_all_succeeded_and_reconstruction_rows(tmp_path: Path) -> None:
    rows = [mission_row(i, **{"factor.wind_m_s": float(i % 2)}) for i in range(4)]
    rows.append(
        reconstruct_row(
            4,
            ok=False,
            error="split orbit: 2 models",
            **{"metric.images_registered": 30.0, "metric.images_total": 48.0},
        )
    )
    rows.append(
        reconstruct_row(
            5,
            **{
                "metric.images_registered": 48.0,
                "metric.images_total": 48.0,
                "metric.dense.faces": 120000.0,
            },
        )
    )
    page = write_campaign_report(write_table(tmp_path / "r.parquet", rows), tmp_path / "out")
    text = page_text(page)
    assert "4 missions: 4 of 4 (100.0 %, 95 % CI 51.0–100.0 %) succeeded" in text
    assert "No factor level had a failure" in text
    assert "None: every mission succeeded." in text
    assert "2 batch reconstructions: 1 of 2 (50.0 %" in text
    assert "run ok images_registered images_total dense.faces error" in text
    assert "t-0004 no 30 48 – split orbit: 2 models" in text
    assert "t-0005 yes 48 48 120000 " in text
    assert "The same in every mission: controller = servo" in text
    assert red_pixels(tmp_path / "out" / "plots" / "distribution_wind_m_s.png") == 0


# ---- bad input ------------------------------------------------------------------------------


def test_bad_input_is_one_clear_error(tmp_path: Path) -> None:
    out = tmp_path / "out"
    cases: list[tuple[Path, str]] = []
    cases.append((tmp_path / "nothing.parquet", r"no campaign results at .*nothing\.parquet"))
    junk = tmp_path / "junk.parquet"
    junk.write_text("not parquet", encoding="utf-8")
    cases.append((junk, r"junk\.parquet: not a readable Parquet results table"))
    other = tmp_path / "other.parquet"
    pq.write_table(pa.Table.from_pylist([{"a": 1, "b": "x"}]), other)
    cases.append((other, r"other\.parquet: campaign row lacks \['mission_id'"))
    empty = write_table(tmp_path / "empty.parquet", [])
    cases.append((empty, r"empty\.parquet has no rows \(no mission has finished yet\)"))
    folder = tmp_path / "not_a_campaign"
    folder.mkdir()
    cases.append((folder, r"not_a_campaign: no campaign results here"))
    for path, message in cases:
        with pytest.raises(ValueError, match=message) as caught:
            write_campaign_report(path, out)
        assert "\n" not in str(caught.value)
        assert "accepted" in str(caught.value)
    assert not out.exists()


def test_nan_metrics_do_not_break_the_page(tmp_path: Path) -> None:
    rows = [
        mission_row(
            i,
            ok=i != 0,
            **{
                "factor.wind_m_s": float(i % 2),
                "metric.radial_error_rms_pct": None if i == 0 else 1.0 + i,
                "metric.heading_error_rms_deg": float("nan"),
            },
        )
        for i in range(4)
    ]
    page = write_campaign_report(write_table(tmp_path / "r.parquet", rows), tmp_path / "out")
    text = page_text(page)
    assert "4 missions: 3 of 4" in text
    # the heading column has no number at all: a dash in the table, no heading plot panel
    assert re.search(r"all 3 of 4 .*?– / –", text)
    assert "heading error RMS (deg): median" not in text
