"""Dashboard benchmark: frame-to-screen latency, server CPU per viewer, 10 viewers and the flight.

Each run is one flight of the real runner and mission, with 1280x720 video at 10 fps paced to the
wall clock, served by the real uvicorn server on 127.0.0.1 and watched by N pages of one headless
Chromium (N = 0, 1 and 10). The vehicle is the kinematic fake vehicle paced to the wall clock,
whose frames carry a 1280x720 synthetic ground image with balls (sim/synthetic.py): the MuJoCo
simulator renders 1280x720 at about 2 frames/s of wall time on this shared 2-core machine, so it
cannot feed 10 fps here (``--vehicle sim`` runs it anyway). The latency of a frame is the time from the vehicle handing the frame to the
session (the capture, wall clock) to its paint in the page (the animation frame after the page
drew it on the canvas, read from the page's ``orbitscanPaints``); send times are stamped by the
server, so the split into server (capture -> send, which includes the mission's analysis of the
frame: the overlays are published with their analysis) and network + browser (send -> paint) is
printed too. Server CPU is this process's CPU time (the simulator, the mission and the server;
Chromium's processes are not counted): CPU per viewer is the rise over no viewers, divided by N.
The flight wall time is compared between 0 and N viewers (floor: within 5 %) as a ratio of
medians within this one run: the flights alternate 0, N, 0, N ... (``--repeats``), so a load
that comes and goes on the machine weighs on both. The N pages get the streams the server gives
them (dashboard/streams.py: the first ``--full-viewers`` the full stream, the others the light
one); ``--all-full`` adds N pages that all get the full stream, and the bare run N WebSocket
clients in a process of their own that decode nothing (the server's own cost). The CPU time of
Chromium's processes (read from /proc over the flight) is printed beside the server's, so the
share of the machine the pages take is plain: on a shared 2-core laptop the browser competes
with the flight; on the operator's tablet it would not.

The mission uses the ``truth`` detector so that the frame analysis (which the dashboard waits
for) does not dominate the figure; ``--detector default`` measures with the colour detector.

Run: ``.venv/bin/python benchmarks/dashboard.py [--shots 12] [--viewers 10] [--repeats 2]
[--full-viewers 2] [--all-full] [--detector truth]``
Prints ``name: value unit`` lines.
"""

from __future__ import annotations

import argparse
import resource
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "dashboard"))

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-background-timer-throttling", "--disable-renderer-backgrounding",
        "--disable-backgrounding-occluded-windows"]  # fmt: skip


def _cpu_s() -> float:
    ru = resource.getrusage(resource.RUSAGE_SELF)
    return ru.ru_utime + ru.ru_stime


def _chromium_cpu() -> dict[int, float]:
    """CPU seconds so far of every Chromium process descended from this one (from /proc)."""
    import os

    tick = os.sysconf("SC_CLK_TCK")
    parent: dict[int, int] = {}
    cpu: dict[int, float] = {}
    names: dict[int, str] = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
        except OSError:
            continue
        name = stat[stat.index("(") + 1 : stat.rindex(")")]
        fields = stat[stat.rindex(")") + 2 :].split()
        pid = int(d.name)
        parent[pid] = int(fields[1])
        cpu[pid] = (int(fields[11]) + int(fields[12])) / tick
        names[pid] = name
    me = os.getpid()

    def mine(pid: int) -> bool:
        for _ in range(64):
            pid = parent.get(pid, 0)
            if pid == me:
                return True
            if pid <= 1:
                return False
        return False

    return {pid: c for pid, c in cpu.items() if "chrom" in names[pid].lower() and mine(pid)}


def _chromium_cpu_since(before: dict[int, float]) -> float:
    now = _chromium_cpu()
    return sum(c - before.get(pid, 0.0) for pid, c in now.items())


def paced_fake_factory():
    """The fake vehicle paced to the wall clock, with a 1280x720 image in every frame."""
    import asyncio
    import dataclasses

    from dashboard_helpers import fake_factory

    from orbitscan.sim.synthetic import SyntheticParams, make_synthetic_frame

    image = make_synthetic_frame(SyntheticParams(width_px=1280, height_px=720), seed=3).image

    def factory(cfg, scene):
        veh = fake_factory(cfg, scene)
        plain_frame = veh.frame
        clock: dict[str, float] = {}

        async def frame():
            f = await plain_frame()
            if not clock:
                clock.update(t0=veh.t_s, wall0=time.monotonic())
            ahead = (veh.t_s - clock["t0"]) - (time.monotonic() - clock["wall0"])
            if ahead > 0:
                await asyncio.sleep(ahead)
            return dataclasses.replace(f, image=image)

        veh.frame = frame
        return veh

    return factory


LIGHT_VIEWERS = """
import asyncio, json, signal, sys, time
import websockets
url, token, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
async def viewer(lat):
    protos = ["orbitscan", "orbitscan.token." + token]
    origin = url.replace("ws://", "http://").rsplit("/", 1)[0]
    cap = None
    async with websockets.connect(url, subprotocols=protos, max_size=None, origin=origin,
                                  compression=None) as ws:
        async for m in ws:
            if isinstance(m, str):
                f = json.loads(m).get("frame")
                cap = f["captured_ms"] if f else None
            elif cap:
                lat.append(time.time() * 1000 - cap)
async def main():
    lat, stop = [], asyncio.Event()
    asyncio.get_running_loop().add_signal_handler(signal.SIGINT, stop.set)
    tasks = [asyncio.create_task(viewer(lat)) for _ in range(n)]
    await stop.wait()
    for t in tasks:
        t.cancel()
    lat.sort()
    print(json.dumps({"frames": len(lat), "median_ms": round(lat[len(lat) // 2], 1) if lat else None}))
asyncio.run(main())
"""


def fly_once(
    browser,
    viewers: int,
    args: argparse.Namespace,
    root: Path,
    *,
    light: bool = False,
    full_viewers: int | None = None,
) -> dict:
    """One flight with ``viewers`` pages watching (or ``light``: bare WebSocket clients in a
    process of their own that receive everything and decode nothing), the first
    ``full_viewers`` (default ``args.full_viewers``) on the full stream; returns wall, CPU
    (server and Chromium) and the pages' paints and streams."""
    from dashboard_helpers import ServedApp, free_port, guard_for_tests

    from orbitscan.app.config import load_fly_config
    from orbitscan.dashboard.server import create_app
    from orbitscan.dashboard.session import FlightSession
    from orbitscan.dashboard.streams import StreamParams

    fly_once.count = getattr(fly_once, "count", 0) + 1
    cfg = load_fly_config(
        out=str(root / f"flight-{fly_once.count}-viewers-{viewers}"),
        shots=args.shots,
        detector=args.detector,
        video_size=(1280, 720),
        still_size=(1280, 720),
        video_rate_hz=10.0,
        realtime=True,
        max_duration_s=600.0,
    )
    session = FlightSession(
        cfg, vehicle_factory=None if args.vehicle == "sim" else paced_fake_factory()
    )
    port = free_port()
    guard = guard_for_tests(port=port)
    full = args.full_viewers if full_viewers is None else full_viewers
    app = create_app(session, guard=guard, fps=20.0, streams=StreamParams(full_viewers=full))
    served = ServedApp(app, port)
    pages = []
    light_proc = None
    try:
        if light:
            import subprocess

            light_proc = subprocess.Popen(
                [sys.executable, "-c", LIGHT_VIEWERS, f"ws://127.0.0.1:{port}/ws", guard.token,
                 str(viewers)],
                stdout=subprocess.PIPE, text=True,
            )  # fmt: skip
            time.sleep(2.0)
        for _ in range(viewers if not light else 0):
            # a context each: a page of its own, as on separate devices
            page = browser.new_context(viewport={"width": 1400, "height": 950}).new_page()
            page.goto(f"http://127.0.0.1:{port}/")
            page.wait_for_selector("#link.link-up", timeout=30_000)
            pages.append(page)
        import httpx

        headers = {"X-Orbitscan-Token": guard.token, "Content-Type": "application/json"}
        base = f"http://127.0.0.1:{port}"
        cpu0 = _cpu_s()
        chromium0 = _chromium_cpu()
        wall0 = time.monotonic()
        httpx.post(
            base + "/api/start", headers=headers, content=b"{}", timeout=60
        ).raise_for_status()
        while True:
            for page in pages:  # keep the pages' event loops served by playwright
                page.evaluate("1")
            state = httpx.get(base + "/api/state", headers=headers, timeout=60).json()
            if state["state"] in ("landed", "error"):
                break
            time.sleep(0.2)
        wall = time.monotonic() - wall0
        cpu = _cpu_s() - cpu0
        chromium = _chromium_cpu_since(chromium0)
        if state["state"] != "landed":
            raise RuntimeError(f"the flight ended in {state['state']}: {state['error']}")
        paints = [page.evaluate("window.orbitscanPaints") for page in pages]
        tiers = [page.evaluate("document.getElementById('link').dataset.tier") for page in pages]
        light_out = None
        if light_proc is not None:
            light_proc.send_signal(2)  # SIGINT: the clients stop and print what they received
            out, _ = light_proc.communicate(timeout=30)
            light_out = out.strip().splitlines()[-1] if out.strip() else None
        frames = state["counts"]["frames"]
        sim_s = state["telemetry"]["t_s"]
    finally:
        for page in pages:
            page.context.close()
        served.stop()
    return {"wall_s": wall, "cpu_s": cpu, "chromium_cpu_s": chromium, "paints": paints,
            "tiers": tiers, "frames": frames, "sim_s": sim_s, "light": light_out}  # fmt: skip


def pct(values: list[float], q: float) -> float:
    values = sorted(values)
    return values[min(len(values) - 1, round(q * (len(values) - 1)))]


def paint_rate(paints: list[dict]) -> float:
    if len(paints) < 2:
        return 0.0
    span_s = (paints[-1]["painted_ms"] - paints[0]["painted_ms"]) / 1000
    return (len(paints) - 1) / max(1e-9, span_s)


def report_run(label: str, r: dict) -> None:
    print(f"# {label}: flight {r['wall_s']:.1f} s wall for {r['sim_s']:.1f} s simulated, "
          f"{r['frames']} frames analysed, server CPU {r['cpu_s']:.1f} s, Chromium CPU "
          f"{r['chromium_cpu_s']:.1f} s", flush=True)  # fmt: skip


def main() -> None:  # long: the runs in order, then every figure printed from them
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--shots", type=int, default=12)
    ap.add_argument("--viewers", type=int, default=10)
    ap.add_argument("--repeats", type=int, default=2, help="flights with 0 and with N viewers")
    ap.add_argument("--full-viewers", type=int, default=2, help="pages on the full stream")
    ap.add_argument("--all-full", action="store_true", help="also N pages all on the full stream")
    ap.add_argument("--detector", default="truth", choices=["truth", "default"])
    ap.add_argument("--vehicle", default="paced-fake", choices=["paced-fake", "sim"])
    args = ap.parse_args()
    from playwright.sync_api import sync_playwright

    n = args.viewers
    with tempfile.TemporaryDirectory() as tmp, sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        root = Path(tmp)
        fly_once(browser, 0, args, root / "warm-up")  # imports, caches: not in the figures
        one = fly_once(browser, 1, args, root)
        report_run("1 viewer", one)
        zero, many = [], []
        for k in range(args.repeats):  # alternating: the machine's load weighs on both
            zero.append(fly_once(browser, 0, args, root))
            report_run(f"0 viewers ({k + 1})", zero[-1])
            many.append(fly_once(browser, n, args, root))
            report_run(f"{n} viewers, {args.full_viewers} on the full stream ({k + 1})", many[-1])
        all_full = fly_once(browser, n, args, root, full_viewers=n) if args.all_full else None
        if all_full is not None:
            report_run(f"{n} viewers, all on the full stream", all_full)
        bare = fly_once(browser, n, args, root, light=True)
        report_run(f"{n} bare WebSocket viewers (received {bare['light']})", bare)
        browser.close()

    paints = one["paints"][0]
    lat = [x["painted_ms"] - x["captured_ms"] for x in paints if x["captured_ms"]]
    srv = [x["sent_ms"] - x["captured_ms"] for x in paints if x["captured_ms"]]
    net = [x["painted_ms"] - x["sent_ms"] for x in paints if x["sent_ms"]]
    print(f"dashboard.frames_painted: {len(paints)} frames")
    print(f"dashboard.paint_rate: {paint_rate(paints):.1f} fps")
    print(f"dashboard.latency_median_ms: {statistics.median(lat):.1f} ms")
    print(f"dashboard.latency_p95_ms: {pct(lat, 0.95):.1f} ms")
    print(f"dashboard.latency_server_median_ms: {statistics.median(srv):.1f} ms")
    print(f"dashboard.latency_browser_median_ms: {statistics.median(net):.1f} ms")

    last = many[-1]
    tiers = last["tiers"]
    by_tier: dict[str, list[list[dict]]] = {"full": [], "light": []}
    for tier, pg in zip(tiers, last["paints"], strict=True):
        by_tier.setdefault(tier or "?", []).append(pg)
    print(f"# {n} viewers: streams {', '.join(str(t) for t in tiers)}")
    for tier, pages in by_tier.items():
        if not pages:
            continue
        lat_t = [x["painted_ms"] - x["captured_ms"] for pg in pages for x in pg if x["captured_ms"]]
        rate = statistics.median(paint_rate(pg) for pg in pages)
        print(f"dashboard.{tier}_stream_pages_{n}_viewers: {len(pages)} pages")
        print(f"dashboard.{tier}_stream_paint_rate_{n}_viewers: {rate:.1f} fps")
        if lat_t:
            print(f"dashboard.{tier}_stream_latency_median_ms_{n}_viewers: "
                  f"{statistics.median(lat_t):.1f} ms")  # fmt: skip
            print(f"dashboard.{tier}_stream_latency_p95_ms_{n}_viewers: {pct(lat_t, 0.95):.1f} ms")

    wall0 = statistics.median(r["wall_s"] for r in zero)
    cpu0_s = statistics.median(r["cpu_s"] for r in zero)  # the same flight each time
    cpu0 = cpu0_s / wall0
    per1 = (one["cpu_s"] - cpu0_s) / one["wall_s"]  # the CPU it gained, over its flight
    print(f"dashboard.server_cpu_no_viewer: {100 * cpu0:.1f} % of a core")
    print(f"dashboard.server_cpu_per_viewer_1: {100 * per1:.1f} % of a core")
    print(f"dashboard.chromium_cpu_1_viewer: {100 * one['chromium_cpu_s'] / one['wall_s']:.1f} "
          "% of a core")  # fmt: skip

    def compare(label: str, runs: list[dict]) -> float:
        wall = statistics.median(r["wall_s"] for r in runs)
        slow = wall / wall0 - 1.0
        server = statistics.median(r["cpu_s"] / r["wall_s"] for r in runs)
        gained = statistics.median((r["cpu_s"] - cpu0_s) / r["wall_s"] for r in runs)
        chromium = statistics.median(r["chromium_cpu_s"] / r["wall_s"] for r in runs)
        print(f"dashboard.flight_wall_s_{label}: {wall:.1f} s")
        print(f"dashboard.flight_slowdown_{label}: {100 * slow:+.1f} %")
        print(f"dashboard.server_cpu_{label}: {100 * server:.1f} % of a core")
        print(f"dashboard.server_cpu_per_viewer_{label}: {100 * gained / n:.1f} % of a core")
        print(f"dashboard.chromium_cpu_{label}: {100 * chromium:.1f} % of a core")
        share = chromium / max(1e-9, chromium + server)
        print(f"dashboard.chromium_share_of_cpu_{label}: {100 * share:.1f} % (Chromium / "
              "(Chromium + server))")  # fmt: skip
        return slow

    print(f"dashboard.flight_wall_s_0_viewers: {wall0:.1f} s (median of {len(zero)})")
    walls = {label: ", ".join(f"{r['wall_s']:.1f}" for r in runs) for label, runs in
             (("0", zero), (str(n), many))}  # fmt: skip
    print(f"# flight walls (s): 0 viewers {walls['0']}; {n} viewers {walls[str(n)]}")
    slow = compare(f"{n}_viewers", many)
    if all_full is not None:
        compare(f"{n}_viewers_all_full", [all_full])
    slow_bare = compare(f"{n}_bare_viewers", [bare])
    latency_ok = statistics.median(lat) <= 100 and pct(lat, 0.95) <= 200
    print(f"dashboard.floor_latency_met: {int(latency_ok)} bool")
    print(f"dashboard.floor_{n}_bare_viewers_within_5pct_met: {int(slow_bare <= 0.05)} bool")
    print(f"dashboard.floor_{n}_chromium_viewers_within_5pct_met: {int(slow <= 0.05)} bool")


if __name__ == "__main__":
    main()
