"""The marker-orbit mission flown over MAVLink: MAVSDK -> UDP -> our SITL, video over HTTP MJPEG.

Everything runs in real time (the SITL paces the simulator to the wall clock), so this is a
short mission (few shots). It shows that `run_flight` drives a MavlinkVehicle end to end and how
much the MAVLink path costs against the in-process simulator. The colour calibration photo is
the simulator's hand-held reference photo (what the operator shoots before take-off).

Prints ``name: value unit`` lines. Usage: ``python benchmarks/sitl_fly.py [--shots N]``.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import socket
import tempfile
import time
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

from orbitscan.app.config import load_fly_config
from orbitscan.app.fly import run_flight
from orbitscan.sitl import Sitl, SitlParams
from orbitscan.vehicles.mavlink import MavlinkParams, MavlinkVehicle


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class _OperatorVehicle(MavlinkVehicle):
    """A MavlinkVehicle plus the operator's pre-flight photo of a ball."""

    sitl: Sitl

    async def reference_photo(self) -> Any:
        return await asyncio.get_running_loop().run_in_executor(None, self.sitl.reference_photo)


async def fly(shots: int, out: str) -> dict[str, Any]:
    params = SitlParams(port=free_udp_port(), video_port=0, video_size=(640, 480), video_fps=10)
    with Sitl(params=params) as sitl:
        assert sitl.video_url is not None
        veh = await _OperatorVehicle.connect(
            f"udpin://127.0.0.1:{params.port}",
            MavlinkParams(video_url=sitl.video_url, stills_from_video=True),
        )
        assert isinstance(veh, _OperatorVehicle)
        veh.sitl = sitl
        cfg = load_fly_config(None, shots=shots, out=out)
        t0 = time.monotonic()
        try:
            result = await run_flight(cfg, vehicle=veh, scene=sitl.scene)
        finally:
            await veh.close()
        summary = dict(result.summary)
        summary["wall_s"] = time.monotonic() - t0
        summary["sitl_landed"] = not sitl.armed and not sitl.in_air
        return summary


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shots", type=int, default=12)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        s = asyncio.run(fly(args.shots, os.path.join(tmp, "run")))
    for key in ("images", "rounds", "duration_s", "wall_s", "landed", "sitl_landed", "error"):
        if key in s:
            print(f"sitl_fly_{key}: {s[key]}")
    for key in ("radial_error_rms_pct", "heading_error_rms_deg"):
        if key in s:
            print(f"sitl_fly_{key}: {s[key]:.2f} {'%' if key.endswith('pct') else 'deg'}")


if __name__ == "__main__":
    main()
