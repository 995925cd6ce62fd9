"""The report of a campaign (``report.html``, ``plots/*.png``, ``tables.md``) from its results
table: the verdict first (missions, success rate with a 95 % Wilson interval, the worst factor
level), then a table per factor level, the metrics' distributions per level, the factors' main
effects, every failure with the command that replays it, the batch reconstructions and what the
missions cost. The page is self-contained and works from file:// (no scripts, no network)."""

from __future__ import annotations

import html
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from orbitscan.core.campaign_stats import (
    Level,
    LevelEffect,
    Proportion,
    main_effects,
    nan_percentile,
    sorted_levels,
    success_rate,
)
from orbitscan.io.atomic import write_text_atomic
from orbitscan.io.campaign_plots import (
    Response,
    level_text,
    plot_level_distributions,
    plot_main_effects,
)
from orbitscan.io.campaign_results import FACTOR_PREFIX, METRIC_PREFIX, read_results
from orbitscan.io.report import REPORT_CSS  # the flight report's look

__all__ = ["CampaignRows", "level_table", "write_campaign_report"]

_ACCEPTED = (
    "accepted: a campaign folder or its results.parquet (what `orbitscan campaign run` writes)"
)
# The per-mission metrics the report plots and summarises: (column, label with unit, short name).
_METRICS = (
    ("metric.radial_error_rms_pct", "radial error RMS (% of distance)", "radial RMS (%)"),
    ("metric.heading_error_rms_deg", "heading error RMS (deg)", "heading RMS (deg)"),
    ("metric.seconds_per_image", "time per image (s, vehicle clock)", "s per image"),
)
# How the verdict names the first two of them: (what, unit).
_VERDICT_METRICS = (("radial error RMS", "% of the distance"), ("heading error RMS", "deg"))
# Batch reconstructions: these figures first when the table has them, then any other metric.
_RECONSTRUCT_FIRST = (
    "images_registered",
    "images_total",
    "models",
    "points",
    "reprojection_error_px",
    "accuracy_frac_within_1cm",
    "completeness_frac",
    "camera_rmse_pct_radius",
)
_NO_LEVEL = "(none)"
_SPLIT = "controller"  # the factor whose levels get a per-level table each
_STYLE = REPORT_CSS + (
    ".verdict{font-size:1.1em;background:#f4f4f4;padding:0.6em 1em;border-left:4px solid #444}"
    "pre.cmd{background:#f8f8f8;padding:4px 8px;white-space:pre-wrap;word-break:break-all;"
    "user-select:all;margin:0 0 1em 0}td.num{text-align:right}"
)


@dataclass(frozen=True, kw_only=True, slots=True)
class CampaignRows:
    """Rows of a results table as columns (name -> one value per row, None where empty)."""

    columns: dict[str, list[Any]]
    n: int

    @classmethod
    def of_table(cls, table: Any) -> CampaignRows:
        """From a ``pyarrow.Table``."""
        return cls(
            columns={c: table.column(c).to_pylist() for c in table.column_names}, n=len(table)
        )

    def where(self, mask: NDArray[np.bool_]) -> CampaignRows:
        keep = np.flatnonzero(mask)
        return CampaignRows(
            columns={c: [v[i] for i in keep] for c, v in self.columns.items()}, n=len(keep)
        )

    def texts(self, name: str) -> list[str]:
        """A column as text ("" for an empty value or a column the table does not have)."""
        return ["" if v is None else str(v) for v in self.columns.get(name, [None] * self.n)]

    def numbers(self, name: str) -> NDArray[np.float64]:
        """A column as floats (NaN for an empty value, a text or a missing column)."""
        vals = self.columns.get(name, [None] * self.n)
        return np.array(
            [float(v) if isinstance(v, int | float) else math.nan for v in vals], float
        ).reshape(-1)

    def flags(self, name: str) -> NDArray[np.bool_]:
        return np.array([v is True for v in self.columns.get(name, [None] * self.n)], bool)

    def levels(self, factor: str) -> list[Level]:
        """The factor's level of each row (``(none)`` where empty)."""
        out: list[Level] = []
        for v in self.columns.get(FACTOR_PREFIX + factor, [None] * self.n):
            if v is None or (isinstance(v, float) and math.isnan(v)):
                out.append(_NO_LEVEL)
            else:
                out.append(float(v) if isinstance(v, int | float) else str(v))
        return out

    def factor_names(self) -> list[str]:
        return sorted(c[len(FACTOR_PREFIX) :] for c in self.columns if c.startswith(FACTOR_PREFIX))


def write_campaign_report(results: Path, out_dir: Path) -> Path:
    """Write ``report.html``, ``plots/*.png`` and ``tables.md`` (the per-level table in
    Markdown) into ``out_dir`` from the campaign results table ``results``; returns the page.

    Raises ValueError (one line naming the file and what is accepted) when ``results`` is
    missing, is not a campaign results table or has no rows."""
    results, out_dir = Path(results), Path(out_dir)
    rows = _load(results)
    kinds = rows.texts("kind")
    missions = rows.where(np.array([k != "reconstruct" for k in kinds], bool))
    rebuilt = rows.where(np.array([k == "reconstruct" for k in kinds], bool))
    plots = out_dir / "plots"
    plots.mkdir(parents=True, exist_ok=True)
    varied = [f for f in missions.factor_names() if len(set(missions.levels(f))) > 1]
    sections = [_verdict_html(missions, rebuilt, varied)]
    if missions.n:
        tables = _level_tables(missions, varied)
        sections += [_level_table_html(title, table) for title, table in tables]
        sections.append(_distributions_html(missions, varied, plots))
        sections.append(_effects_html(missions, varied, plots))
        sections.append(_failures_html(missions, varied))
        sections.append(_cost_html(missions))
        write_text_atomic(
            out_dir / "tables.md",
            "\n".join(f"## {title}\n\n{_level_table_markdown(t)}" for title, t in tables),
        )
    if rebuilt.n:
        sections.append(_reconstruct_html(rebuilt))
    sections.append(_METHOD_NOTE)
    name = next((c for c in rows.texts("campaign") if c), results.stem)
    page = out_dir / "report.html"
    write_text_atomic(page, _page(name, "".join(sections)))
    return page


def _load(path: Path) -> CampaignRows:
    if not path.exists():
        raise ValueError(f"no campaign results at {path} (nothing there); {_ACCEPTED}")
    try:
        table = read_results(path)
    except ValueError as exc:
        text = str(exc) if str(path) in str(exc) else f"{path}: {exc}"
        if "accepted" not in text:
            text += f"; {_ACCEPTED}"
        raise ValueError(text) from None
    if len(table) == 0:
        raise ValueError(
            f"campaign results {path} has no rows (no mission has finished yet); "
            "accepted: a table with at least one row"
        )
    return CampaignRows.of_table(table)


def _pct(p: Proportion) -> str:
    """``171 of 180 (95.0 %, 95 % CI 90.8-97.3 %)``"""
    return (
        f"{p.successes} of {p.n} ({100 * p.rate:.1f} %, 95 % CI "
        f"{100 * p.low:.1f}&ndash;{100 * p.high:.1f} %)"
    )


def _num(x: float, digits: int = 3) -> str:
    return "&ndash;" if not math.isfinite(x) else f"{x:.{digits}g}"


@dataclass(frozen=True, kw_only=True, slots=True)
class LevelRow:
    """One line of the per-level table: all missions (factor "all") or one factor level."""

    factor: str
    level: str
    success: Proportion
    p50: tuple[float, ...]  # per metric of _METRICS
    p90: tuple[float, ...]


def level_table(rows: CampaignRows, factors: Sequence[str]) -> list[LevelRow]:
    """Success rate and metric percentiles (p50, p90) of all missions, then per level of each
    factor in ``factors``."""
    ok = rows.flags("ok")
    metrics = [rows.numbers(col) for col, _, _ in _METRICS]

    def line(factor: str, level: str, pick: NDArray[np.bool_]) -> LevelRow:
        return LevelRow(
            factor=factor,
            level=level,
            success=success_rate(ok[pick]),
            p50=tuple(nan_percentile(m[pick], 50) for m in metrics),
            p90=tuple(nan_percentile(m[pick], 90) for m in metrics),
        )

    out = [line("all", "", np.ones(rows.n, bool))]
    for f in factors:
        lv = np.array(rows.levels(f), dtype=object)
        out += [line(f, level_text(x), lv == x) for x in sorted_levels(list(lv))]
    return out


def _worst_level(
    rows: CampaignRows, factors: Sequence[str]
) -> tuple[str, Level, Proportion] | None:
    """The level with the lowest success rate (ties: the largest mean radial error)."""
    ok = rows.flags("ok")
    radial = rows.numbers(_METRICS[0][0])
    best: tuple[float, float, str, Level, Proportion] | None = None
    for f in factors:
        lv = np.array(rows.levels(f), dtype=object)
        for x in sorted_levels(list(lv)):
            pick = lv == x
            p = success_rate(ok[pick])
            r = radial[pick]
            mean_r = float(np.mean(r[np.isfinite(r)])) if np.isfinite(r).any() else -math.inf
            key = (p.rate, -mean_r, f, x, p)
            if best is None or key[:2] < best[:2]:
                best = key
    return None if best is None else (best[2], best[3], best[4])


def _verdict_html(missions: CampaignRows, rebuilt: CampaignRows, varied: Sequence[str]) -> str:
    parts = []
    if missions.n:
        ok = missions.flags("ok")
        p = success_rate(ok)
        parts.append(f"{missions.n} missions: {_pct(p)} succeeded.")
        worst = _worst_level(missions, varied)
        if worst is not None and worst[2].rate < 1.0:
            f, x, wp = worst
            parts.append(
                f"Worst factor level: {html.escape(f)} = {html.escape(level_text(x))}, "
                f"{_pct(wp)} succeeded."
            )
        elif worst is not None:
            f, x, _ = worst
            parts.append(
                "No factor level had a failure; the largest mean radial error is at "
                f"{html.escape(f)} = {html.escape(level_text(x))}."
            )
        figs = []
        for (col, _, _), (what, unit) in zip(_METRICS[:2], _VERDICT_METRICS, strict=True):
            v = missions.numbers(col)
            if np.isfinite(v).any():
                figs.append(
                    f"{what}: median {_num(nan_percentile(v, 50))} {unit}, "
                    f"90th percentile {_num(nan_percentile(v, 90))} {unit}"
                )
        if figs:
            text = "; ".join(figs)
            parts.append(text[0].upper() + text[1:] + ".")
        n_fail = int((~ok).sum())
        if n_fail:
            parts.append(
                f"{n_fail} failure{'s' if n_fail != 1 else ''}, each listed below with the "
                "command that replays it."
            )
        fixed = [
            f"{html.escape(f)} = {html.escape(level_text(missions.levels(f)[0]))}"
            for f in missions.factor_names()
            if f not in varied
        ]
        if fixed:
            parts.append("The same in every mission: " + ", ".join(fixed) + ".")
    if rebuilt.n:
        parts.append(
            f"{rebuilt.n} batch reconstructions: {_pct(success_rate(rebuilt.flags('ok')))} "
            "succeeded."
        )
    versions = sorted(
        {v for v in missions.texts("code_version") + rebuilt.texts("code_version") if v}
    )
    if len(versions) > 1:
        parts.append(
            f"The rows come from {len(versions)} code versions ({html.escape(', '.join(versions))}): "
            "compare them with care."
        )
    elif versions:
        parts.append(f"Code version {html.escape(versions[0])}.")
    return f'<p class="verdict">{" ".join(parts)}</p>'


def _level_tables(rows: CampaignRows, varied: Sequence[str]) -> list[tuple[str, list[LevelRow]]]:
    """The per-level table of all missions, then one per level of the controller when it
    varies (the two loops' errors differ too much to be read mixed)."""
    out = [("Per factor level", level_table(rows, varied))]
    if _SPLIT in varied:
        lv = np.array(rows.levels(_SPLIT), dtype=object)
        others = [f for f in varied if f != _SPLIT]
        for x in sorted_levels(list(lv)):
            title = f"Per factor level, {_SPLIT} = {level_text(x)}"
            out.append((title, level_table(rows.where(lv == x), others)))
    return out


def _level_table_html(title: str, table: Sequence[LevelRow]) -> str:
    head = "".join(f"<th>{html.escape(short)} p50 / p90</th>" for _, _, short in _METRICS)
    body = ""
    for r in table:
        cells = "".join(
            f'<td class="num">{_num(a)} / {_num(b)}</td>' for a, b in zip(r.p50, r.p90, strict=True)
        )
        body += (
            f"<tr><td>{html.escape(r.factor)}</td><td>{html.escape(r.level)}</td>"
            f"<td>{_pct(r.success)}</td>{cells}</tr>"
        )
    return (
        f"<h2>{html.escape(title)}</h2><table><tr><th>factor</th><th>level</th>"
        f"<th>succeeded</th>{head}</tr>{body}</table>"
    )


def _level_table_markdown(table: Sequence[LevelRow]) -> str:
    head = " | ".join(f"{short} p50 / p90" for _, _, short in _METRICS)
    lines = [
        f"| factor | level | succeeded | success (95 % CI) | {head} |",
        "|" + "---|" * (4 + len(_METRICS)),
    ]
    for r in table:
        s = r.success
        cells = " | ".join(f"{_md(a)} / {_md(b)}" for a, b in zip(r.p50, r.p90, strict=True))
        lines.append(
            f"| {r.factor} | {r.level} | {s.successes} / {s.n} | {100 * s.rate:.1f} % "
            f"({100 * s.low:.1f}-{100 * s.high:.1f}) | {cells} |"
        )
    return "\n".join(lines) + "\n"


def _md(x: float) -> str:
    return "-" if not math.isfinite(x) else f"{x:.3g}"


def _responses(rows: CampaignRows) -> list[Response]:
    return [
        Response(label=label, values=rows.numbers(col))
        for col, label, _ in _METRICS
        if np.isfinite(rows.numbers(col)).any()
    ]


def _distributions_html(rows: CampaignRows, factors: Sequence[str], plots: Path) -> str:
    responses = _responses(rows)
    if not responses or not factors:
        return ""
    out = "<h2>Distributions per factor level</h2>"
    for f in factors:
        name = f"distribution_{_file_part(f)}.png"
        plot_level_distributions(plots / name, f, rows.levels(f), responses, ~rows.flags("ok"))
        cap = (
            f"{', '.join(r.label for r in responses)} per level of {f} (box: quartiles; "
            "a dot per mission, a red cross if it failed)"
        )
        out += (
            f'<figure><img src="plots/{html.escape(name)}" alt="{html.escape(cap)}">'
            f"<figcaption>{html.escape(cap)}</figcaption></figure>"
        )
    return out


def _file_part(text: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in text)


def _effects_html(rows: CampaignRows, factors: Sequence[str], plots: Path) -> str:
    if not factors:
        return ""
    responses = [Response(label="success (%)", values=100.0 * rows.flags("ok").astype(float))]
    responses += _responses(rows)
    effects: list[tuple[str, list[tuple[str, list[LevelEffect]]]]] = [
        (r.label, [(f, main_effects(rows.levels(f), r.values)) for f in factors]) for r in responses
    ]
    plot_main_effects(plots / "main_effects.png", effects)
    head = "".join(f"<th>{html.escape(r.label)}</th>" for r in responses)
    body = ""
    for i, f in enumerate(factors):
        for j, lv in enumerate(effects[0][1][i][1]):
            cells = "".join(
                f'<td class="num">{_signed(per_factor[i][1][j].effect)}</td>'
                for _, per_factor in effects
            )
            body += (
                f"<tr><td>{html.escape(f)}</td><td>{html.escape(level_text(lv.level))}</td>"
                f"<td>{lv.n}</td>{cells}</tr>"
            )
    grand = "".join(f'<td class="num">{_num(float(np.nanmean(r.values)))}</td>' for r in responses)
    cap = "Main effects: each level's mean minus the grand mean (a row per response)"
    return (
        "<h2>Main effects</h2><p>Each level's mean minus the mean of all missions (missions "
        "that did not measure a metric are left out of its means).</p>"
        "<table><tr><th>factor</th><th>level</th><th>missions</th>"
        f"{head}</tr><tr><td>grand mean</td><td></td><td>{rows.n}</td>{grand}</tr>{body}</table>"
        f'<figure><img src="plots/main_effects.png" alt="{cap}"><figcaption>{cap}'
        "</figcaption></figure>"
    )


def _cell(x: float) -> str:
    """A count as an integer, any other figure to 4 significant digits."""
    if math.isfinite(x) and x == round(x) and abs(x) < 1e12:
        return str(int(x))
    return _num(x, 4)


def _signed(x: float) -> str:
    return "&ndash;" if not math.isfinite(x) else f"{x:+.3g}"


def _failures_html(rows: CampaignRows, factors: Sequence[str]) -> str:
    """Every failed mission: its levels of the varied ``factors``, seed, attempts, land
    reason, error and replay command."""
    fail = np.flatnonzero(~rows.flags("ok"))
    if not len(fail):
        return "<h2>Failures</h2><p>None: every mission succeeded.</p>"
    ids, seeds, replay = rows.texts("mission_id"), rows.texts("seed"), rows.texts("replay")
    reasons, errors, attempts = (
        rows.texts("land_reason"),
        rows.texts("error"),
        rows.texts("attempts"),
    )
    levels = {f: rows.levels(f) for f in factors}
    out = f"<h2>Failures ({len(fail)})</h2>"
    for i in fail:
        where = ", ".join(f"{f} = {level_text(levels[f][i])}" for f in factors)
        out += (
            f"<h3>{html.escape(ids[i])}</h3><p>{html.escape(where)}; seed {html.escape(seeds[i])}"
            + (f"; {html.escape(attempts[i])} attempts" if attempts[i] not in ("", "1") else "")
            + f"<br>land reason: {html.escape(reasons[i] or 'none')}"
            + (f"<br>error: {html.escape(errors[i])}" if errors[i] else "")
            + f'</p><pre class="cmd">{html.escape(replay[i])}</pre>'
        )
    return out


def _cost_html(rows: CampaignRows) -> str:
    cpu, wall = rows.numbers("cpu_s"), rows.numbers("wall_s")
    if not np.isfinite(cpu).any() and not np.isfinite(wall).any():
        return ""
    retried = int(np.sum(rows.numbers("attempts") > 1))
    return (
        "<h2>Cost</h2><table>"
        f"<tr><th>CPU s per mission (median / p90)</th><td>{_num(nan_percentile(cpu, 50))} / "
        f"{_num(nan_percentile(cpu, 90))}</td></tr>"
        f"<tr><th>CPU s in all</th><td>{_num(float(np.nansum(cpu)), 4)}</td></tr>"
        f"<tr><th>wall s per mission (median / p90)</th><td>{_num(nan_percentile(wall, 50))} / "
        f"{_num(nan_percentile(wall, 90))}</td></tr>"
        f"<tr><th>missions retried</th><td>{retried}</td></tr></table>"
    )


def _reconstruct_html(rows: CampaignRows) -> str:
    have = [c[len(METRIC_PREFIX) :] for c in rows.columns if c.startswith(METRIC_PREFIX)]
    have = [k for k in have if np.isfinite(rows.numbers(METRIC_PREFIX + k)).any()]
    keys = [k for k in _RECONSTRUCT_FIRST if k in have] + sorted(
        k for k in have if k not in _RECONSTRUCT_FIRST
    )
    head = "".join(f"<th>{html.escape(k)}</th>" for k in keys)
    ids, ok, errors = rows.texts("mission_id"), rows.flags("ok"), rows.texts("error")
    values = {k: rows.numbers(METRIC_PREFIX + k) for k in keys}
    body = "".join(
        f"<tr><td>{html.escape(ids[i])}</td><td>{'yes' if ok[i] else 'no'}</td>"
        + "".join(f'<td class="num">{_cell(values[k][i])}</td>' for k in keys)
        + f"<td>{html.escape(errors[i])}</td></tr>"
        for i in range(rows.n)
    )
    return (
        f"<h2>Batch reconstructions ({rows.n})</h2><p>{_pct(success_rate(ok))} succeeded.</p>"
        f"<table><tr><th>run</th><th>ok</th>{head}<th>error</th></tr>{body}</table>"
    )


_METHOD_NOTE = (
    "<h2>How to read this page</h2><p>A mission succeeded when the table's <code>ok</code> "
    "column says so (the engine's judgement of the flight: its round flown and landed). The "
    "interval is the Wilson score interval at 95 %, which stays inside 0-100 % and is not "
    "empty when every mission succeeded or failed. Radial and heading errors are the RMS "
    "against the simulator's ground truth over one mission (see orbitscan.core.orbit_metrics); "
    "time per image is vehicle-clock seconds per photo. A main effect is the mean over the "
    "missions at one level minus the mean over all missions; in a balanced design (full "
    "factorial, orthogonal array) each factor's effects sum to zero and do not mix with the "
    "other factors' main effects.</p>"
)


def _page(name: str, body: str) -> str:
    return (
        "<!doctype html><html><head><meta charset='utf-8'>"
        f"<title>orbitscan campaign report: {html.escape(name)}</title>"
        f"<style>{_STYLE}</style></head><body>"
        f"<h1>Campaign report: {html.escape(name)}</h1>{body}</body></html>"
    )
