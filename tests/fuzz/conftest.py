"""The fuzz suite's hypothesis profiles, valid sample files and the stubs that keep `fly` and
`dashboard` from flying or serving.

`fly`, `track` and `dashboard` run for real up to the flight or the server, which are stubs
here (named for what they do): a real flight per example would take minutes.

The default profile is quick enough for `make test` (seeded: the same examples every run); the
long one (`ORBITSCAN_FUZZ=long`, what `make fuzz` sets) draws hundreds of new examples per verb.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pytest
from fuzz_helpers import fuzz_profile_name
from fuzz_sample_files import make_samples
from hypothesis import HealthCheck, Phase, settings

# Not collected as a doctest module: another folder's conftest.py may hold the module name
# "conftest" by then (pytest --doctest-modules tests/fuzz tests/dashboard fails otherwise).
collect_ignore = ["conftest.py"]

_HEALTH = [HealthCheck.too_slow, HealthCheck.filter_too_much, HealthCheck.data_too_large]

settings.register_profile(
    "orbitscan-fuzz",
    max_examples=20,
    deadline=None,
    derandomize=True,
    database=None,
    # no shrinking: a breach is reported with the command line as drawn (a timeout shrunk
    # would cost 10 s per step)
    phases=[Phase.explicit, Phase.generate],
    suppress_health_check=_HEALTH,
    print_blob=False,
)
settings.register_profile(
    "orbitscan-fuzz-long",
    max_examples=400,
    deadline=None,
    database=None,
    phases=[Phase.explicit, Phase.generate, Phase.shrink],
    suppress_health_check=_HEALTH,
    print_blob=True,
)

FUZZ_PROFILE = fuzz_profile_name()
if os.environ.get("ORBITSCAN_FUZZ_EXAMPLES"):  # e.g. a quick look at one verb, or a soak
    settings.register_profile(
        FUZZ_PROFILE,
        settings.get_profile(FUZZ_PROFILE),
        max_examples=int(os.environ["ORBITSCAN_FUZZ_EXAMPLES"]),
    )


@pytest.fixture(scope="session")
def fuzz_samples(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, bytes], Path]:
    """The valid example of every file kind the CLI reads, and a valid run folder."""
    return make_samples(tmp_path_factory.mktemp("fuzz-samples"))


@pytest.fixture(autouse=True)
def _crash_files_in_tmp(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The tracebacks of internal errors go under the test's folder, not ~/.cache."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))


@pytest.fixture
def fuzz_root(tmp_path: Path) -> Iterator[Path]:
    """A folder for the examples' files (their crash tracebacks go under it too)."""
    yield tmp_path


def stub_flight_runner_validates_config_only(
    cfg: Any, *, progress: Any = None, calibration: Any = None, scene: Any = None
) -> Any:
    """Stands in for app.fly.fly in the fuzz of `fly`'s flags: reads the scene and the
    calibration the flight would read first, reports one progress step, flies nothing."""
    from orbitscan.io.calibration import load_calibration
    from orbitscan.sim.scene import load_scene

    scene = load_scene(cfg.scene)
    if calibration is not None:
        load_calibration(calibration)
    if progress is not None:
        progress(
            {"rounds": 0.0, "levels": cfg.levels, "images": 0, "battery": 1.0, "phase": "stub"}
        )
    summary = {
        "images": 0,
        "rounds": 0,
        "duration_s": 0.0,
        "landed": True,
        "run_dir": str(cfg.out),
        "scene": scene.name,
    }
    return SimpleNamespace(run_dir=cfg.out, summary=summary)


async def stub_mavlink_flight_connects_nowhere(cfg: Any, url: str, **kwargs: Any) -> Any:
    """Stands in for cli.fly._fly_mavlink: no socket is opened for a fuzzed --connect URL."""
    return stub_flight_runner_validates_config_only(
        cfg, progress=kwargs.get("progress"), calibration=kwargs.get("calibration")
    )


def stub_track_runner_validates_config_only(cfg: Any, *, progress: Any = None) -> Any:
    """Stands in for app.track.runner.track in the fuzz of `track`'s flags: reads the scene and
    the route the run would read first, reports one progress step, flies nothing."""
    from orbitscan.io.routes import load_route
    from orbitscan.sim.scene import load_scene

    load_scene(cfg.scene)
    load_route(cfg.route)
    if progress is not None:
        progress({"t_s": 0.0, "phase": "stub", "frames": 0, "photos": 0})
    summary = {
        "verdict": "stub",
        "frames": 0,
        "in_view_frac": 0.0,
        "centre_error_rms_pct_width": 0.0,
        "centre_error_p95_pct_width": 0.0,
        "blur_max_px": 0.0,
        "target_gsd_mm": 0.0,
        "landed": True,
        "run_dir": str(cfg.out),
    }
    return SimpleNamespace(run_dir=cfg.out, summary=summary)


async def stub_mavlink_tracking_connects_nowhere(cfg: Any, url: str, *args: Any, **kw: Any) -> Any:
    """Stands in for cli.track._track_mavlink: no socket is opened for a fuzzed --connect URL."""
    return stub_track_runner_validates_config_only(cfg)


def stub_server_returns_at_once(app: Any, **kwargs: Any) -> None:
    """Stands in for uvicorn.run in the fuzz of `dashboard`: nothing is served."""


@pytest.fixture
def no_flight_no_server(monkeypatch: pytest.MonkeyPatch) -> None:
    import uvicorn

    import orbitscan.app.fly
    import orbitscan.app.track.runner
    import orbitscan.cli.fly
    import orbitscan.cli.track

    monkeypatch.setattr(orbitscan.app.fly, "fly", stub_flight_runner_validates_config_only)
    monkeypatch.setattr(
        orbitscan.app.track.runner, "track", stub_track_runner_validates_config_only
    )
    monkeypatch.setattr(orbitscan.cli.fly, "_fly_mavlink", stub_mavlink_flight_connects_nowhere)
    monkeypatch.setattr(
        orbitscan.cli.track, "_track_mavlink", stub_mavlink_tracking_connects_nowhere
    )
    monkeypatch.setattr(uvicorn, "run", stub_server_returns_at_once)
