"""The campaign results table: schema, parts and compaction, one row per mission."""

from __future__ import annotations

import math

import pyarrow as pa
import pytest

from orbitscan.io.campaign_results import (
    RESULTS_FILE,
    compact_results,
    factor_columns,
    flatten_metrics,
    metric_columns,
    read_results,
    write_part,
    write_rows,
)


def row(mission_id: str, index: int, **extra) -> dict:
    base = dict(
        mission_id=mission_id,
        campaign="c",
        index=index,
        kind="mission",
        seed=index,
        ok=True,
        land_reason="round complete",
        error="",
        wall_s=2.0,
        cpu_s=1.5,
        attempts=1,
        code_version="0.1.0+abc",
        replay=f"orbitscan fly --seed {index}",
    )
    base.update(extra)
    return base


def test_schema_order_and_types(tmp_path):
    rows = [
        row(
            "a",
            0,
            **{
                "factor.wind_speed_m_s": 3,
                "factor.scene": "tower",
                "metric.images": 9,
                "metric.plan.time_s": 1.5,
            },
        ),
        row(
            "b",
            1,
            **{
                "factor.wind_speed_m_s": 6.0,
                "factor.scene": "default",
                "metric.images": 10.0,
                "metric.radial_error_rms_pct": math.nan,
            },
        ),
    ]
    path = write_rows(tmp_path / "r.parquet", rows)
    t = read_results(path)
    assert t.column_names[:4] == ["mission_id", "campaign", "index", "kind"]
    assert t.column_names[-6:] == [
        "wall_s",
        "cpu_s",
        "worker_max_rss_mb",
        "attempts",
        "code_version",
        "replay",
    ]
    assert factor_columns(t) == ["factor.scene", "factor.wind_speed_m_s"]
    assert t.schema.field("factor.wind_speed_m_s").type == pa.float64()
    assert t.schema.field("factor.scene").type == pa.string()
    assert set(metric_columns(t)) == {
        "metric.images",
        "metric.plan.time_s",
        "metric.radial_error_rms_pct",
    }
    assert t.schema.field("index").type == pa.int64() and t.schema.field("ok").type == pa.bool_()
    # a metric one row lacks is null there, a NaN stays NaN
    assert t.column("metric.plan.time_s").to_pylist() == [1.5, None]
    assert math.isnan(t.column("metric.radial_error_rms_pct").to_pylist()[1])


def test_parts_then_compaction_keep_one_row_per_mission(tmp_path):
    write_part(tmp_path, row("a", 0, **{"metric.images": 9.0}))
    write_part(tmp_path, row("b", 1))
    write_part(tmp_path, row("a", 0, attempts=2, **{"metric.images": 9.0}))  # a retried task
    t = read_results(tmp_path)
    assert t.column("mission_id").to_pylist() == ["a", "b"]
    assert t.column("attempts").to_pylist() == [2, 1]
    compact_results(tmp_path)
    assert not list((tmp_path / "parts").glob("*.parquet"))
    write_part(tmp_path, row("c", 2))
    t = read_results(tmp_path)
    assert t.column("mission_id").to_pylist() == ["a", "b", "c"]
    assert read_results(tmp_path / RESULTS_FILE).num_rows == 2


def test_bad_rows_and_paths_are_refused(tmp_path):
    with pytest.raises(ValueError, match="lacks"):
        write_rows(tmp_path / "x.parquet", [{"mission_id": "a"}])
    with pytest.raises(ValueError, match="kind"):
        write_rows(tmp_path / "x.parquet", [row("a", 0, kind="other")])
    with pytest.raises(ValueError, match="unknown column"):
        write_rows(tmp_path / "x.parquet", [row("a", 0, colour="red")])
    with pytest.raises(ValueError, match="no campaign results"):
        read_results(tmp_path)
    (tmp_path / "bad.parquet").write_text("not parquet")
    with pytest.raises(ValueError, match="not a readable Parquet"):
        read_results(tmp_path / "bad.parquet")


def test_flatten_metrics_skips_text_lists_and_flags():
    summary = {
        "images": 9,
        "landed": True,
        "run_dir": "x",
        "wall_s": 3.0,
        "battery_plan": {"photos": 9, "sorties": [{"photos": [1, 9]}], "text": "t"},
    }
    assert flatten_metrics(summary, skip=["wall_s"]) == {
        "metric.images": 9.0,
        "metric.battery_plan.photos": 9.0,
    }
