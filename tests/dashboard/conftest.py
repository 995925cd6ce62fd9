"""One headless Chromium for the browser tests of a module, and a small finished run."""

from __future__ import annotations

from pathlib import Path

import pytest

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


@pytest.fixture(scope="module")  # module: the sync playwright owns the thread's event loop
def chromium():
    if not CHROMIUM.exists():
        pytest.skip("Debian chromium is not installed (apt-get install chromium)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        try:
            yield browser
        finally:
            browser.close()


@pytest.fixture(scope="session")
def finished_run(tmp_path_factory):
    """A small finished run (fake vehicle, 8 shots, 160x120) in a runs folder, with a 3D model
    folder beside its report (the link target only: no reconstruction runs here)."""
    import asyncio
    import concurrent.futures

    from dashboard_helpers import fake_factory, short_config

    from orbitscan.app.runner import run_flight
    from orbitscan.sim.scene import load_scene

    runs = tmp_path_factory.mktemp("runs")
    cfg = short_config(runs / "statue", shots=8)
    scene = load_scene(cfg.scene)
    # in a thread: the sync playwright of a browser test may already own this thread's loop
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        pool.submit(
            asyncio.run, run_flight(cfg, vehicle=fake_factory(cfg, scene), scene=scene)
        ).result()
    (runs / "statue" / "model").mkdir()
    (runs / "statue" / "model" / "cloud.ply").write_text("ply\nformat ascii 1.0\nend_header\n")
    (runs / "not-a-run").mkdir()
    return runs / "statue"
