"""The runner's safety paths on the fake vehicle: hold and land come before logging (a full disk
never keeps the drone up), and the operator's abort acts before the orbit too."""

from __future__ import annotations

import asyncio
import errno
import time
from pathlib import Path

import pytest

from orbitscan.app.config import load_fly_config
from orbitscan.app.runner import run_flight
from orbitscan.io.cameras import find_camera
from orbitscan.io.flightlog import FlightLog
from orbitscan.sim.scene import load_scene
from orbitscan.vehicles.fake import FakeScript, FakeVehicle


def fake(
    scene, cls: type[FakeVehicle] = FakeVehicle, script: FakeScript | None = None
) -> FakeVehicle:
    """A ``cls`` on ``scene``'s markers and start; ``script`` None: 3 cm/s velocity noise."""
    cam = find_camera(scene.camera)
    st = scene.start
    return cls(
        markers_in_world=scene.markers_in_world(),
        start_position_in_world=st.position_in_world,
        start_yaw=st.yaw,
        video=cam.intrinsics.scaled(640, 480),
        still=cam.intrinsics.scaled(64, 48),
        script=script or FakeScript(velocity_noise_m_s=0.03),
    )


def names(veh: FakeVehicle) -> list[str]:
    return [c[1] for c in veh.commands]


def test_a_full_disk_still_holds_and_lands(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    original = FlightLog.write

    def write(self: FlightLog, kind: str, t_s: float, **fields: object) -> None:
        if self.records >= 60:  # mid-orbit
            raise OSError(errno.ENOSPC, "No space left on device")
        original(self, kind, t_s, **fields)

    monkeypatch.setattr(FlightLog, "write", write)
    scene = load_scene()
    veh = fake(scene)
    cfg = load_fly_config(detector="truth", out=str(tmp_path / "run"), shots=24)
    with pytest.raises(OSError, match="No space left"):
        asyncio.run(run_flight(cfg, vehicle=veh, scene=scene))
    assert names(veh)[-2:] == ["hold", "land"]
    assert veh.landed_once and not veh.in_air and not veh.armed
    assert not veh._setpoint.any()  # no velocity left active


def test_abort_during_the_climb_lands_before_the_return_to_start(tmp_path: Path) -> None:
    scene = load_scene()
    veh = fake(scene)
    cfg = load_fly_config(detector="truth", out=str(tmp_path / "run"), shots=24)
    result = asyncio.run(run_flight(cfg, vehicle=veh, scene=scene, abort=lambda: veh.t_s > 0.5))
    assert names(veh) == ["takeoff", "hold", "land"]  # no gimbal, no return flight
    s = result.summary
    assert s["landed"] and "abort" in s["land_reason"] and s["images"] == 0


class SlowTakeoff(FakeVehicle):
    """A take-off that waits on the wall clock, as a real one does for tens of seconds."""

    async def takeoff(self, height_m: float) -> None:
        await super().takeoff(height_m)
        await asyncio.sleep(30.0)


def test_abort_cancels_a_call_in_progress(tmp_path: Path) -> None:
    scene = load_scene()
    veh = fake(scene, SlowTakeoff, script=FakeScript())
    cfg = load_fly_config(detector="truth", out=str(tmp_path / "run"), shots=24)
    t0 = time.monotonic()
    result = asyncio.run(
        run_flight(cfg, vehicle=veh, scene=scene, abort=lambda: time.monotonic() - t0 > 0.3)
    )
    assert names(veh) == ["takeoff", "hold", "land"]
    assert result.summary["landed"] and not veh.in_air


class SlowCamera(FakeVehicle):
    """A camera that keeps the orbit waiting on the wall clock (a real one can take 30 s)."""

    stuck = False

    async def capture_photo(self):
        if self.in_air and self._last_photo_s > 0:  # the second photo of the orbit
            self.stuck = True
            await asyncio.sleep(30.0)
        return await super().capture_photo()


def test_abort_during_a_slow_photo_in_the_orbit_lands(tmp_path: Path) -> None:
    from orbitscan.app.params import RunnerParams

    scene = load_scene()
    veh = fake(scene, SlowCamera, script=FakeScript())
    cfg = load_fly_config(detector="truth", out=str(tmp_path / "run"), shots=24)

    def abort() -> bool:  # pressed while the camera keeps the orbit waiting
        return veh.stuck

    result = asyncio.run(
        run_flight(
            cfg, vehicle=veh, scene=scene, abort=abort, runner=RunnerParams(abort_grace_s=0.3)
        )
    )
    assert names(veh)[-2:] == ["hold", "land"] and not veh.in_air
    assert result.summary["landed"] and "did not answer" in result.summary["land_reason"]


@pytest.mark.parametrize("configured", [None, 0.15])
def test_a_camera_height_the_vehicle_does_not_report_is_warned_of_unless_configured(
    tmp_path: Path, configured: float | None
) -> None:
    from orbitscan.io.flightlog import read_flight_log

    scene = load_scene()
    cfg = load_fly_config(
        detector="truth",
        out=str(tmp_path / "run"),
        shots=8,
        camera_height_landed=configured,
        max_duration_s=15.0,  # the warning is at the take-off: no need of the round
    )
    result = asyncio.run(run_flight(cfg, vehicle=fake(scene), scene=scene))
    log = read_flight_log(result.run_dir / "flight.jsonl")
    said = [r for r in log if r.get("message") == "camera height unknown"]
    assert len(said) == (1 if configured is None else 0)
    if said:
        assert "camera_height_landed" in said[0]["warning"]
