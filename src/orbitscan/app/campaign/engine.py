"""Run a campaign on Ray: one task per mission, rows streamed to Parquet as tasks finish.

The campaign folder (``--out``)::

    campaign.toml, campaign.json    the file as given, and what was expanded from it
    missions/<id>/fly.toml, scene.toml, attempts   each mission's inputs (its replay flies them)
    runs/<id>/                      each mission's run folder (flight.jsonl, report, ...)
    parts/<id>.parquet              a row per mission finished since the last compaction
    results.parquet                 the compacted table (io/campaign_results.py)

Why parts and a compacted table: each row is on the disk (atomically) the moment its mission
ends, without rewriting a growing table per mission; a stopped campaign keeps every finished
mission, and ``--resume`` runs only the missions with no row. A part is named by the mission's
id, so a task Ray ran twice (a killed worker) still leaves one row. The parts are folded into
``results.parquet`` every ``compact_every`` rows and at the end.
"""

from __future__ import annotations

import datetime as dt
import json
import shlex
import subprocess
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from orbitscan.app.campaign.cluster import (
    RaySession,
    check_client_support,
    parse_address,
    probe_address,
    ray_session,
)
from orbitscan.app.campaign.spec import Campaign, Mission, mission_id
from orbitscan.app.campaign.tasks import (
    MissionJob,
    ReconstructJob,
    base_row,
    kept_worlds_for,
    mission_inputs,
    run_mission,
    run_reconstruction,
    world_group,
)
from orbitscan.io.atomic import write_text_atomic
from orbitscan.io.campaign_results import (
    RESULTS_FILE,
    compact_results,
    read_results,
    write_part,
)

__all__ = [
    "CampaignOutcome",
    "ProgressFn",
    "code_version",
    "reconstruct_runs",
    "replay_command",
    "run_campaign",
    "submission_order",
]

ProgressFn = Callable[[dict[str, Any]], None]
MANIFEST = "campaign.json"
_MB = 2**20


@dataclass(frozen=True, kw_only=True, slots=True)
class CampaignOutcome:
    """What a campaign run did."""

    name: str
    out_dir: Path
    results: Path
    missions: int  # in the campaign
    ran: int  # flown (or reconstructed) now
    resumed: int  # rows already there, not run again
    ok: int  # of those run now
    failed: int  # of those run now
    wall_s: float
    cluster: bool
    dashboard_url: str | None
    interrupted: bool = False

    def to_dict(self) -> dict[str, Any]:
        return {
            "campaign": self.name,
            "out_dir": str(self.out_dir),
            "results": str(self.results),
            "missions": self.missions,
            "ran": self.ran,
            "resumed": self.resumed,
            "ok": self.ok,
            "failed": self.failed,
            "wall_s": round(self.wall_s, 2),
            "cluster": self.cluster,
            "dashboard_url": self.dashboard_url,
            "interrupted": self.interrupted,
        }


def code_version() -> str:
    """The package version and the git commit of its source (``+dirty`` with local changes).

    >>> code_version().startswith("0.")
    True
    """
    import orbitscan

    version = orbitscan.__version__
    here = str(Path(orbitscan.__file__).resolve().parent)
    try:
        commit = subprocess.run(
            ["git", "-C", here, "rev-parse", "--short=12", "HEAD"],
            capture_output=True, text=True, timeout=10, check=True,
        ).stdout.strip()  # fmt: skip
        dirty = subprocess.run(
            ["git", "-C", here, "status", "--porcelain", "--untracked-files=no"],
            capture_output=True, text=True, timeout=10, check=True,
        ).stdout.strip()  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return version
    return f"{version}+{commit}" + ("+dirty" if dirty else "") if commit else version


def submission_order(missions: Sequence[Mission]) -> list[Mission]:
    """The order missions go to Ray: seed by seed (every run of the design with the first
    seed, then with the next), so a campaign stopped early holds whole replicates of the design
    rather than every seed of its first runs."""
    rank = {seed: i for i, seed in enumerate(dict.fromkeys(m.seed for m in missions))}
    return sorted(missions, key=lambda m: (rank[m.seed], m.index))


def replay_command(out_dir: Path, mission: Mission) -> str:
    """The ``orbitscan fly`` command that flies ``mission`` again, into ``replay/<id>``."""
    out = Path(out_dir).resolve()
    fly, scene = mission_inputs(out, mission.mission_id)
    args = ["orbitscan", "fly", "--config", str(fly), "--scene", str(scene),
            "--seed", str(mission.seed), "--out", str(out / "replay" / mission.mission_id),
            "--overwrite"]  # fmt: skip
    for spec in mission.faults:
        args += ["--fault", spec]
    return shlex.join(args)


def _check_address(address: str | None) -> None:
    """An unreachable cluster is refused before the campaign folder is touched."""
    if address is not None:
        target = parse_address(address)
        probe_address(target)
        check_client_support(target)


def _with_images(campaign: Campaign, images: str | None) -> Campaign:
    if images is None or images == campaign.images:
        return campaign
    missions = [
        replace(m, fly={**m.fly, "images": images}) if "images" in m.fly else m
        for m in campaign.missions
    ]
    return replace(campaign, images=images, missions=missions)  # type: ignore[arg-type]


def _open_out(out: Path, manifest: dict[str, Any], *, resume: bool) -> set[str]:
    """Check the campaign folder; the ids of the missions that already have a row."""
    path = out / MANIFEST
    if path.is_file():
        try:
            earlier = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise ValueError(f"--out {out}: {MANIFEST} is not readable ({exc})") from exc
        if not resume:
            raise ValueError(
                f"--out {out} holds campaign {earlier.get('name')!r} already; accepted: "
                "--resume to run its missing missions, or another --out"
            )
        if earlier.get("fingerprint") != manifest["fingerprint"]:
            raise ValueError(
                f"--resume {out}: the campaign's missions changed since it was started (its "
                f"file {earlier.get('source')}); accepted: the same campaign, or another --out"
            )
        try:
            table = read_results(out)
        except ValueError:
            return set()
        return set(table.column("mission_id").to_pylist())
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise ValueError(
            f"--out {out} is not empty and holds no campaign; accepted: a new or empty folder"
        )
    return set()


def _write_manifest(out: Path, campaign: Campaign, version: str) -> None:
    out.mkdir(parents=True, exist_ok=True)
    manifest = _manifest(campaign)
    manifest.update(code_version=version, started_utc=dt.datetime.now(dt.UTC).isoformat())
    write_text_atomic(out / "campaign.toml", campaign.text)
    write_text_atomic(out / MANIFEST, json.dumps(manifest, indent=2) + "\n")


def _manifest(campaign: Campaign) -> dict[str, Any]:
    return {
        "name": campaign.name,
        "source": campaign.source,
        "fingerprint": campaign.fingerprint(),
        "design": campaign.design,
        "missions": len(campaign.missions),
        "factors": campaign.factors,
    }


def run_campaign(
    campaign: Campaign,
    out_dir: Path,
    *,
    workers: int | None = None,
    address: str | None = None,
    images: str | None = None,
    resume: bool = False,
    dashboard: bool = False,
    progress: ProgressFn | None = None,
    on_session: Callable[[RaySession], None] | None = None,
    mission_fn: Callable[[MissionJob], dict[str, Any]] = run_mission,
    compact_every: int = 50,
) -> CampaignOutcome:
    """Fly every mission of ``campaign`` without a row in ``out_dir`` as Ray tasks.

    The folder is checked before Ray starts (an earlier campaign needs ``resume``, and the
    same missions); ``on_session`` hears which Ray it runs on (a cluster's dashboard link).
    ``mission_fn`` is the task (default :func:`run_mission`; a test wraps it). Ctrl-C stops
    the campaign: the finished rows are kept (``interrupted`` in the outcome).
    """
    out = Path(out_dir)
    _check_address(address)
    campaign = _with_images(campaign, images)
    done = _open_out(out, _manifest(campaign), resume=resume)
    version = code_version()
    if not (out / MANIFEST).is_file():
        _write_manifest(out, campaign, version)
    todo = [m for m in submission_order(campaign.missions) if m.mission_id not in done]
    kept = kept_worlds_for(len({world_group(m.fly, m.scene) for m in campaign.missions}))
    jobs = []
    for m in todo:
        fly, scene = mission_inputs(out, m.mission_id)
        fly.parent.mkdir(parents=True, exist_ok=True)
        write_text_atomic(fly, m.fly_toml)
        write_text_atomic(scene, m.scene_toml)
        jobs.append(MissionJob(
            mission_id=m.mission_id, campaign=campaign.name, index=m.index, levels=m.levels,
            seed=m.seed, fly_toml=m.fly_toml, scene_toml=m.scene_toml, faults=m.faults,
            out_dir=str(out.resolve()), code_version=version,
            replay=replay_command(out, m), mission_report=campaign.mission_report,
            kept_worlds=kept,
        ))  # fmt: skip
    options = dict(
        num_cpus=1, memory=campaign.memory_mb * _MB, max_retries=campaign.max_retries,
        retry_exceptions=False,
    )  # fmt: skip
    return _stream(
        jobs, mission_fn, options, out, name=campaign.name, total=len(campaign.missions),
        resumed=len(campaign.missions) - len(todo), workers=workers, address=address,
        dashboard=dashboard, progress=progress, on_session=on_session,
        compact_every=compact_every,
    )  # fmt: skip


def reconstruct_runs(
    runs: Sequence[Path],
    out_dir: Path,
    *,
    workers: int | None = None,
    address: str | None = None,
    dense: str | None = None,
    memory_mb: int = 3000,
    progress: ProgressFn | None = None,
    on_session: Callable[[RaySession], None] | None = None,
) -> CampaignOutcome:
    """Reconstruct each run folder as a Ray task (io/reconstruct); rows of kind
    ``reconstruct`` in ``out_dir``'s table. ``dense`` is the dense model's quality, or None
    for the sparse model only."""
    out = Path(out_dir)
    _check_address(address)
    folders = [Path(r).resolve() for r in runs]
    for f in folders:
        if not (f / "images").is_dir():
            raise ValueError(f"{f}: not a run folder with images/; accepted: run folders")
    if out.exists() and any(out.iterdir()):
        raise ValueError(f"--out {out} is not empty; accepted: a new or empty folder")
    out.mkdir(parents=True, exist_ok=True)
    version = code_version()
    jobs = []
    for i, f in enumerate(folders):
        rid = mission_id({"run": str(f), "dense": dense}, -1)
        args = ["orbitscan", "reconstruct", str(f)]
        args += ["--quality", dense] if dense is not None else ["--no-dense"]
        jobs.append(ReconstructJob(
            mission_id=rid, campaign="reconstruct", index=i, run_dir=str(f),
            seed=_run_seed(f), dense=dense, code_version=version, replay=shlex.join(args),
            levels={"run": f.name}, out_dir=str(out.resolve()),
        ))  # fmt: skip
    options = dict(num_cpus=1, memory=memory_mb * _MB, max_retries=2, retry_exceptions=False)
    return _stream(
        jobs, run_reconstruction, options, out, name="reconstruct", total=len(jobs),
        resumed=0, workers=workers, address=address, dashboard=False, progress=progress,
        on_session=on_session, compact_every=50,
    )  # fmt: skip


def _run_seed(run_dir: Path) -> int:
    import tomllib

    try:
        doc = tomllib.loads((run_dir / "config.toml").read_text(encoding="utf-8"))
        return int(doc.get("seed", -1))
    except (OSError, ValueError):
        return -1


def _failure_row(job: MissionJob | ReconstructJob, kind: str, exc: BaseException) -> dict:
    """The row of a task Ray gave up on (its worker died every time it was tried)."""
    row = base_row(job, kind)
    counter = Path(job.out_dir) / "missions" / job.mission_id / "attempts"
    try:
        row["attempts"] = int(counter.read_text(encoding="utf-8").strip())
    except (OSError, ValueError):
        row["attempts"] = 0
    row["error"] = f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"[:2000]
    return row


def _check_memory(per_task_b: int, available_b: float | None) -> None:
    """A task that asks for more memory than Ray has would wait for ever: refuse it."""
    if available_b is not None and per_task_b > available_b:
        raise ValueError(
            f"each task declares {per_task_b / _MB:.0f} MB but Ray has {available_b / _MB:.0f} MB "
            "for tasks; accepted: a campaign memory_mb below that"
        )


def _stream(
    jobs: Sequence[MissionJob | ReconstructJob],
    fn: Callable[..., dict[str, Any]],
    options: dict[str, Any],
    out: Path,
    *,
    name: str,
    total: int,
    resumed: int,
    workers: int | None,
    address: str | None,
    dashboard: bool,
    progress: ProgressFn | None,
    on_session: Callable[[RaySession], None] | None,
    compact_every: int,
) -> CampaignOutcome:
    """Submit every job, write each row as its task finishes, compact, report progress."""
    t0 = time.perf_counter()
    ok = failed = since_compact = 0
    interrupted = False
    kind = "mission" if all(isinstance(j, MissionJob) for j in jobs) else "reconstruct"
    with ray_session(workers=workers, address=address, dashboard=dashboard) as session:
        if on_session is not None:
            on_session(session)
        import ray

        _check_memory(options["memory"], ray.cluster_resources().get("memory"))
        remote = ray.remote(fn).options(**options)
        pending = {remote.remote(job): job for job in jobs}

        def report() -> None:
            if progress is not None:
                progress({"total": total, "done": resumed + ok + failed, "ok": ok,
                          "failed": failed, "running": min(len(pending), session.cpus)})  # fmt: skip

        report()
        try:
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1, timeout=1.0)
                for ref in ready:
                    job = pending.pop(ref)
                    try:
                        row = ray.get(ref)
                    except ray.exceptions.RayError as exc:
                        row = _failure_row(job, kind, exc)
                    write_part(out, row)
                    ok, failed = (ok + 1, failed) if row["ok"] else (ok, failed + 1)
                    since_compact += 1
                    if since_compact >= compact_every:
                        compact_results(out)
                        since_compact = 0
                report()
        except KeyboardInterrupt:
            interrupted = True
            for ref in pending:
                ray.cancel(ref, force=True)
        if ok + failed or (out / "parts").is_dir():
            compact_results(out)
    return CampaignOutcome(
        name=name, out_dir=out, results=out / RESULTS_FILE, missions=total, ran=ok + failed,
        resumed=resumed, ok=ok, failed=failed, wall_s=time.perf_counter() - t0,
        cluster=session.cluster, dashboard_url=session.dashboard_url, interrupted=interrupted,
    )  # fmt: skip
