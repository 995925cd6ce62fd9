"""The SITL's video as a client sees it: frame rate, capture-to-arrival latency and the stamp
of every frame, at 640x480, while the simulated drone flies (the renderer shares the SITL
thread with the physics and MAVLink).

Starts ``orbitscan sitl`` as a child process (its own interpreter, as a camera is its own
computer), reads the HTTP MJPEG stream for ``--seconds`` and prints ``name: value unit``
lines: the frame rate received (wall clock, and per simulated second: a loaded machine slows
the SITL's clock and the video with it), the median and 90th percentile age of a frame on arrival
(wall clock at arrival minus its ``X-Capture-Time-Unix-Us``; the child and this process share
the clock), how many X-Frame-Seq numbers were skipped, and the SITL's simulated-time factor.
A full-resolution still is timed too (``--still-size``, default the camera's 4000x3000), with
the longest silence of the autopilot's ATTITUDE stream while it renders (the SITL renders stills
off its loop: telemetry goes on).

Usage::

    python benchmarks/sitl_video.py [--seconds 20] [--fps 15] [--still-size 4000x3000]
"""

from __future__ import annotations

import argparse
import itertools
import socket
import statistics
import subprocess
import sys
import time
import urllib.request


def _free_port(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _read_stream(url: str, seconds: float) -> list[tuple[float, int, int]]:
    """(arrival wall s, capture unix us, seq) of every part received within ``seconds``."""
    out: list[tuple[float, int, int]] = []
    with urllib.request.urlopen(url, timeout=30) as r:
        t_end = time.time() + seconds
        while time.time() < t_end:
            line = r.readline()
            if not line.startswith(b"--frame"):
                continue
            headers: dict[str, str] = {}
            while (h := r.readline().strip()) != b"":
                k, _, v = h.decode().partition(":")
                headers[k.strip().lower()] = v.strip()
            r.read(int(headers["content-length"]))
            out.append(
                (time.time(), int(headers["x-capture-time-unix-us"]), int(headers["x-frame-seq"]))
            )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--fps", type=float, default=15.0)
    ap.add_argument("--still-size", default="4000x3000")
    args = ap.parse_args()
    udp, http = _free_port(socket.SOCK_DGRAM), _free_port(socket.SOCK_STREAM)
    cmd = [sys.executable, "-m", "orbitscan", "sitl", "--port", str(udp), "--video-port",
           str(http), "--video-fps", str(args.fps), "--still-size", args.still_size,
           "--duration", str(args.seconds + 60)]  # fmt: skip
    child = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)
    try:
        assert child.stderr is not None
        child.stderr.readline()
        _read_stream(f"http://127.0.0.1:{http}/video.mjpg", 2.0)  # the renderer's start-up
        frames = _read_stream(f"http://127.0.0.1:{http}/video.mjpg", args.seconds)
        still_s, gap_s = _still(udp, http)
    finally:
        child.terminate()
        child.wait(20)
    arrivals = [f[0] for f in frames]
    ages_ms = sorted((a - c * 1e-6) * 1000 for a, c, _ in frames)
    seqs = [f[2] for f in frames]
    skipped = sum(b - a - 1 for a, b in itertools.pairwise(seqs))
    span = arrivals[-1] - arrivals[0]
    caps = [f[1] * 1e-6 for f in frames]
    print(f"sitl_video.fps_received: {(len(frames) - 1) / span:.2f} fps")
    print(f"sitl_video.fps_asked: {args.fps:g} fps")
    print(f"sitl_video.fps_per_simulated_s: {(len(frames) - 1) / (caps[-1] - caps[0]):.2f} fps")
    print(f"sitl_video.frames: {len(frames)} frames")
    print(f"sitl_video.seq_skipped: {skipped} frames")
    print(f"sitl_video.age_on_arrival_median: {statistics.median(ages_ms):.1f} ms")
    print(f"sitl_video.age_on_arrival_p90: {ages_ms[int(0.9 * (len(ages_ms) - 1))]:.1f} ms")
    print(f"sitl_video.capture_clock_vs_wall: {(caps[-1] - caps[0]) / span:.3f} s/s")
    print(f"sitl_video.still_{args.still_size}: {still_s:.2f} s")
    print(f"sitl_video.attitude_gap_during_still_max: {gap_s:.2f} s")


def _still(udp: int, http: int) -> tuple[float, float]:
    """Seconds from IMAGE_START_CAPTURE to the fetched file of one full-size still, and the
    longest gap (s) between two autopilot ATTITUDE messages meanwhile."""
    from pymavlink import mavutil

    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{udp}", source_system=245,
                                      source_component=190)  # fmt: skip
    try:
        conn.wait_heartbeat(timeout=30)
        t0 = time.time()
        conn.mav.command_long_send(1, 100, 2000, 0, 0, 0, 1, 1, 0, 0, 0)
        last, gap, msg = time.time(), 0.0, None
        while msg is None and time.time() - t0 < 60:
            m = conn.recv_match(type=["ATTITUDE", "CAMERA_IMAGE_CAPTURED"], blocking=True,
                                timeout=1.0)  # fmt: skip
            if m is not None and m.get_type() == "CAMERA_IMAGE_CAPTURED":
                msg = m
            elif m is not None and m.get_srcComponent() == 1:
                now = time.time()
                gap, last = max(gap, now - last), now
        if msg is None:
            return float("nan"), gap
        with urllib.request.urlopen(msg.file_url, timeout=30) as r:
            r.read()
        return time.time() - t0, gap
    finally:
        conn.close()


if __name__ == "__main__":
    main()
