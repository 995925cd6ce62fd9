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
The flight wall time is compared between 0 and 10 viewers (floor: within 5 %), with 10 Chromium
pages on this machine (their decoding and drawing compete with the flight for the same cores)
and with 10 bare WebSocket clients in a process of their own (the server's own cost).

The mission uses the ``truth`` detector so that the frame analysis (which the dashboard waits
for) does not dominate the figure; ``--detector default`` measures with the colour detector.

Run: ``.venv/bin/python benchmarks/dashboard.py [--shots 12] [--viewers 10] [--detector truth]``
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
    browser, viewers: int, args: argparse.Namespace, root: Path, *, light: bool = False
) -> dict:
    """One flight with ``viewers`` pages watching (or ``light``: bare WebSocket clients in a
    process of their own that receive everything and decode nothing); returns wall, CPU and
    the pages' paints."""
    from dashboard_helpers import ServedApp, free_port, guard_for_tests

    from orbitscan.app.config import load_fly_config
    from orbitscan.dashboard.server import create_app
    from orbitscan.dashboard.session import FlightSession

    cfg = load_fly_config(
        out=str(root / f"viewers-{viewers}"),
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
    served = ServedApp(create_app(session, guard=guard, fps=20.0), port)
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
        wall0 = time.monotonic()
        httpx.post(base + "/api/start", headers=headers, content=b"{}").raise_for_status()
        while True:
            for page in pages:  # keep the pages' event loops served by playwright
                page.evaluate("1")
            state = httpx.get(base + "/api/state", headers=headers).json()
            if state["state"] in ("landed", "error"):
                break
            time.sleep(0.2)
        wall = time.monotonic() - wall0
        cpu = _cpu_s() - cpu0
        if state["state"] != "landed":
            raise RuntimeError(f"the flight ended in {state['state']}: {state['error']}")
        paints = [page.evaluate("window.orbitscanPaints") for page in pages]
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
    return {"wall_s": wall, "cpu_s": cpu, "paints": paints, "frames": frames, "sim_s": sim_s,
            "light": light_out}  # fmt: skip


def pct(values: list[float], q: float) -> float:
    values = sorted(values)
    return values[min(len(values) - 1, round(q * (len(values) - 1)))]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--shots", type=int, default=12)
    ap.add_argument("--viewers", type=int, default=10)
    ap.add_argument("--detector", default="truth", choices=["truth", "default"])
    ap.add_argument("--vehicle", default="paced-fake", choices=["paced-fake", "sim"])
    args = ap.parse_args()
    from playwright.sync_api import sync_playwright

    with tempfile.TemporaryDirectory() as tmp, sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        root = Path(tmp)
        runs = {}
        fly_once(browser, 0, args, root / "warm-up")  # imports, caches: not in the figures
        for n in (0, 1, args.viewers):
            runs[n] = fly_once(browser, n, args, root)
            r = runs[n]
            print(f"# {n} viewer(s): flight {r['wall_s']:.1f} s wall for {r['sim_s']:.1f} s "
                  f"simulated, {r['frames']} frames analysed, server CPU {r['cpu_s']:.1f} s",
                  flush=True)  # fmt: skip
        runs["light"] = fly_once(browser, args.viewers, args, root, light=True)
        r = runs["light"]
        print(f"# {args.viewers} bare WebSocket viewers: flight {r['wall_s']:.1f} s wall, "
              f"server CPU {r['cpu_s']:.1f} s, received {r['light']}", flush=True)  # fmt: skip
        browser.close()

    one = runs[1]["paints"][0]
    lat = [x["painted_ms"] - x["captured_ms"] for x in one if x["captured_ms"]]
    srv = [x["sent_ms"] - x["captured_ms"] for x in one if x["captured_ms"]]
    net = [x["painted_ms"] - x["sent_ms"] for x in one if x["sent_ms"]]
    span_s = (one[-1]["painted_ms"] - one[0]["painted_ms"]) / 1000 if len(one) > 1 else 1e-9
    fps = (len(one) - 1) / max(1e-9, span_s)
    print(f"dashboard.frames_painted: {len(one)} frames")
    print(f"dashboard.paint_rate: {fps:.1f} fps")
    print(f"dashboard.latency_median_ms: {statistics.median(lat):.1f} ms")
    print(f"dashboard.latency_p95_ms: {pct(lat, 0.95):.1f} ms")
    print(f"dashboard.latency_server_median_ms: {statistics.median(srv):.1f} ms")
    print(f"dashboard.latency_browser_median_ms: {statistics.median(net):.1f} ms")
    srv_n = [x["sent_ms"] - x["captured_ms"] for pg in runs[args.viewers]["paints"] for x in pg
             if x["captured_ms"]]  # fmt: skip
    print(
        f"dashboard.latency_server_median_ms_{args.viewers}_viewers: {statistics.median(srv_n):.1f} ms"
    )
    many = [x["painted_ms"] - x["captured_ms"] for pg in runs[args.viewers]["paints"] for x in pg
            if x["captured_ms"]]  # fmt: skip
    print(f"dashboard.latency_median_ms_{args.viewers}_viewers: {statistics.median(many):.1f} ms")
    per_page = [
        statistics.median([x["painted_ms"] - x["captured_ms"] for x in pg if x["captured_ms"]])
        for pg in runs[args.viewers]["paints"]
    ]
    print(f"# per page medians (ms): {', '.join(f'{m:.0f}' for m in per_page)}; "
          f"frames painted: {', '.join(str(len(pg)) for pg in runs[args.viewers]['paints'])}")  # fmt: skip
    print(f"dashboard.latency_p95_ms_{args.viewers}_viewers: {pct(many, 0.95):.1f} ms")
    base_cpu = runs[0]["cpu_s"] / runs[0]["wall_s"]
    for n in (1, args.viewers):  # the same flight each time: the CPU it gained, per viewer
        per = (runs[n]["cpu_s"] - runs[0]["cpu_s"]) / n / runs[n]["wall_s"]
        print(f"dashboard.server_cpu_per_viewer_{n}: {100 * per:.1f} % of a core")
    print(f"dashboard.server_cpu_no_viewer: {100 * base_cpu:.1f} % of a core")
    slow = runs[args.viewers]["wall_s"] / runs[0]["wall_s"] - 1.0
    print(f"dashboard.flight_wall_s_0_viewers: {runs[0]['wall_s']:.1f} s")
    print(f"dashboard.flight_wall_s_{args.viewers}_viewers: {runs[args.viewers]['wall_s']:.1f} s")
    print(f"dashboard.flight_slowdown_{args.viewers}_viewers: {100 * slow:+.1f} %")
    light = runs["light"]
    slow_light = light["wall_s"] / runs[0]["wall_s"] - 1.0
    per_light = (light["cpu_s"] - runs[0]["cpu_s"]) / args.viewers / light["wall_s"]
    print(f"dashboard.server_cpu_per_bare_viewer_{args.viewers}: {100 * per_light:.1f} % of a core")
    print(f"dashboard.flight_slowdown_{args.viewers}_bare_viewers: {100 * slow_light:+.1f} %")
    latency_ok = statistics.median(lat) <= 100 and pct(lat, 0.95) <= 200
    print(f"dashboard.floor_latency_met: {int(latency_ok)} bool")
    print(f"dashboard.floor_10_bare_viewers_within_5pct_met: {int(slow_light <= 0.05)} bool")
    print(f"dashboard.floor_10_chromium_viewers_within_5pct_met: {int(slow <= 0.05)} bool")


if __name__ == "__main__":
    main()
