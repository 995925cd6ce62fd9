"""`orbitscan campaign run|report|reconstruct`: many seeded missions, or many reconstructions,
as Ray tasks (local by default, a cluster with --address), results in one Parquet table."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import typer
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TaskID,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from orbitscan.cli.common import CliError, check_count, err_console, print_json

__all__ = ["register"]

campaign_app = typer.Typer(
    help="Campaigns: many seeded missions or reconstructions on Ray, results in Parquet.",
    no_args_is_help=True,
)
_IMAGES = ("none", "low", "full")
_WORKERS = typer.Option(
    None, "--workers", help="CPUs of the local Ray instance (default: all of this machine)."
)
_ADDRESS = typer.Option(
    None,
    "--address",
    help="Run on this Ray cluster: ray://HOST:PORT (Ray Client) or HOST:PORT (head GCS).",
)
_JSON = typer.Option(False, "--json", help="Print the summary as one JSON document.")


def _check_ray_flags(workers: int | None, address: str | None) -> None:
    check_count(workers, what="--workers", lo=1, hi=4096)
    if workers is not None and address is not None:
        raise CliError(
            "--workers sizes a local Ray instance; a cluster (--address) has its own; "
            "accepted: one of them"
        )
    if address is not None:
        from orbitscan.app.campaign.cluster import (
            check_client_support,
            parse_address,
            probe_address,
        )

        target = parse_address(address)
        probe_address(target)
        check_client_support(target)


@contextlib.contextmanager
def _progress_bar(what: str, *, transient: bool) -> Iterator[Callable[[dict[str, Any]], None]]:
    """A live bar on stderr: done of total, running, failed, elapsed and ETA."""
    with Progress(
        TextColumn(f"[bold]{what}[/]"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("running {task.fields[running]}  failed {task.fields[failed]}"),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
        console=err_console,
        transient=transient,
    ) as bar:
        tasks: list[TaskID] = []

        def progress(p: dict[str, Any]) -> None:
            if not tasks:
                tasks.append(bar.add_task(what, total=p["total"], running=0, failed=0))
            bar.update(tasks[0], completed=p["done"], running=p["running"], failed=p["failed"])

        yield progress


def _on_session(what: str) -> Callable[[Any], None]:
    """Said once Ray runs (every check passed): what runs where, the dashboard link."""

    def said(session: Any) -> None:
        where = "a Ray cluster" if session.cluster else "a local Ray instance"
        err_console.print(f"{what} on {where} ({session.cpus} CPUs)", markup=False)
        if session.dashboard_url:
            err_console.print(f"Ray dashboard: {session.dashboard_url}", markup=False)

    return said


def _finish(outcome: Any, json_out: bool, extra: dict[str, Any]) -> None:
    doc = {**outcome.to_dict(), **extra}
    if json_out:
        print_json(doc)
    else:
        err_console.print(
            f"{outcome.name}: {outcome.ran} run now ({outcome.ok} ok, {outcome.failed} failed), "
            f"{outcome.resumed} kept from before, of {outcome.missions}; {outcome.wall_s:.0f} s "
            f"-> {outcome.results}",
            markup=False,
            soft_wrap=True,
        )
    if outcome.interrupted:
        err_console.print(
            f"campaign stopped: {outcome.resumed + outcome.ran} of {outcome.missions} "
            f"rows kept in {outcome.out_dir} (--resume runs the rest)",
            markup=False,
        )
        raise typer.Exit(130)


def run(
    file: Path = typer.Argument(..., help="Campaign TOML (factors, levels, seeds, design)."),
    out: Path = typer.Option(..., "--out", help="Campaign folder (results, runs, inputs)."),
    workers: int | None = _WORKERS,
    address: str | None = _ADDRESS,
    images: str | None = typer.Option(
        None, "--images", help="What each mission keeps: none | low | full (default: the file's)."
    ),
    resume: bool = typer.Option(
        False, "--resume", help="Continue the campaign in --out: run only the missing rows."
    ),
    dashboard: bool = typer.Option(
        False, "--dashboard", help="Start the Ray dashboard with the local instance."
    ),
    json_out: bool = _JSON,
) -> None:
    """Fly every mission of FILE as a Ray task (the same flight as `orbitscan fly`); each row
    goes to OUT/results.parquet as its mission ends."""
    from orbitscan.app.campaign import load_campaign, run_campaign

    if images is not None and images not in _IMAGES:
        raise CliError(f"--images {images!r}; accepted: {', '.join(_IMAGES)}")
    campaign = load_campaign(file)
    _check_ray_flags(workers, address)
    what = f"campaign {campaign.name}: {len(campaign.missions)} missions ({campaign.design})"
    with _progress_bar("campaign", transient=json_out) as progress:
        outcome = run_campaign(
            campaign, out, workers=workers, address=address, images=images, resume=resume,
            dashboard=dashboard, progress=progress, on_session=_on_session(what),
        )  # fmt: skip
    _finish(outcome, json_out, {"design": campaign.design})


def report(
    results: Path = typer.Argument(..., help="Campaign folder or its results .parquet file."),
    out: Path | None = typer.Option(
        None, "--out", help="Folder for the page (default: the campaign folder)."
    ),
) -> None:
    """Write the campaign's report page: success rate, errors per factor level, failures with
    the command that replays each."""
    try:
        from orbitscan.io.campaign_report import write_campaign_report
    except ModuleNotFoundError as exc:
        if exc.name != "orbitscan.io.campaign_report":
            raise
        raise CliError(
            "campaign report: the report page is not part of this build yet "
            "(orbitscan.io.campaign_report); the table is readable with pyarrow"
        ) from None
    if not results.exists():
        raise CliError(f"{results}: no such file or folder; accepted: a campaign folder")
    target = out if out is not None else (results if results.is_dir() else results.parent)
    page = write_campaign_report(results, target)
    err_console.print(f"report -> {page}", markup=False)


def reconstruct(
    runs: list[Path] = typer.Argument(..., help="Run folders (as written by orbitscan fly)."),
    out: Path = typer.Option(..., "--out", help="Folder for the results table."),
    workers: int | None = _WORKERS,
    address: str | None = _ADDRESS,
    dense: bool = typer.Option(
        True, "--dense/--no-dense", help="Make each dense 3D model after the sparse one."
    ),
    quality: str = typer.Option("normal", "--quality", help="Dense quality: draft|normal|high."),
    json_out: bool = _JSON,
) -> None:
    """Reconstruct each run folder (as `orbitscan reconstruct` does) as a Ray task; a row of
    kind "reconstruct" per run in OUT/results.parquet."""
    from orbitscan.app.campaign import reconstruct_runs
    from orbitscan.io.reconstruct.dense import QUALITIES

    if quality not in QUALITIES:
        raise CliError(f"--quality {quality!r}; accepted: {', '.join(QUALITIES)}")
    _check_ray_flags(workers, address)
    missing = [str(r) for r in runs if not (r / "images").is_dir()]
    if missing:
        raise CliError(f"not run folders with images/: {', '.join(missing[:3])}; accepted: "
                       "folders written by orbitscan fly (--images full or low)")  # fmt: skip
    with _progress_bar("reconstruct", transient=json_out) as progress:
        outcome = reconstruct_runs(
            runs, out, workers=workers, address=address, dense=quality if dense else None,
            progress=progress, on_session=_on_session(f"reconstruct: {len(runs)} runs"),
        )  # fmt: skip
    _finish(outcome, json_out, {})


campaign_app.command("run")(run)
campaign_app.command("report")(report)
campaign_app.command("reconstruct")(reconstruct)


def register(app: typer.Typer) -> None:
    app.add_typer(campaign_app, name="campaign")
