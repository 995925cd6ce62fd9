"""The simulator's injected faults: each strikes when asked and shows only as a real one would."""

from __future__ import annotations

import asyncio

import cv2
import numpy as np
import pytest

from orbitscan.sim.scene import load_scene
from orbitscan.vehicles.faults import Fault, FaultParams
from orbitscan.vehicles.sim_faults import FaultySimVehicle


class _Killed(Exception):
    pass


def _vehicle(*faults: Fault, **kw) -> FaultySimVehicle:
    kw.setdefault("video_size", (160, 120))
    kw.setdefault("still_size", (320, 240))
    kw.setdefault("shadow_size", 1024)
    return FaultySimVehicle(load_scene(), faults=faults, **kw)


def _sharpness(image: np.ndarray) -> float:
    grey = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
    return float(cv2.Laplacian(grey, cv2.CV_64F).var())


def test_the_nth_photo_comes_back_blurred_or_dark_and_its_jpeg_too() -> None:
    async def shoot() -> list:
        v = _vehicle(Fault(kind="blur-photo", photo=2), Fault(kind="dark-photo", photo=3))
        await v.takeoff(4.0)
        photos = [await v.capture_photo() for _ in range(4)]
        injected = list(v.injected)
        await v.close()
        return [photos, injected]

    photos, injected = asyncio.run(shoot())
    sharp = [_sharpness(p.image) for p in photos]
    mean = [float(p.image.mean()) for p in photos]
    # the drone hovers: photos 1 and 4 are alike; 2 is blurred, 3 dark
    assert sharp[1] < 0.5 * min(sharp[0], sharp[3])
    assert mean[2] < 0.25 * min(mean[0], mean[3])
    assert abs(mean[1] - mean[0]) < 0.1 * mean[0]
    for p in photos:  # the written JPEG is the spoilt image, not the clean one
        decoded = cv2.imdecode(np.frombuffer(p.jpeg, np.uint8), cv2.IMREAD_COLOR)[:, :, ::-1]
        assert np.array_equal(decoded, p.image)
    assert [(e["fault"], e["photo"]) for e in injected] == [
        ("blur-photo@2", 2),
        ("dark-photo@3", 3),
    ]


def test_timed_faults_battery_gust_hidden_markers_and_kill() -> None:
    killed: list[float] = []
    faults = (
        Fault(kind="battery", battery_frac=0.5, t_s=1.0),
        Fault(kind="kill", t_s=5.0),
        # after the take-off (about 10 s)
        Fault(kind="markers-hidden", t_s=14.0, until_s=15.0),
        Fault(kind="gust", t_s=16.0),
    )

    async def fly() -> dict:
        v = _vehicle(*faults, on_kill=lambda: killed.append(v.t_s))
        await v.takeoff(4.0)
        out: dict = {"battery": (await v.telemetry()).battery_frac, "airborne": v.t_s}
        await v.sleep(14.2 - v.t_s)
        out["hidden"] = await v.frame()
        await v.sleep(15.2 - v.t_s)
        out["shown"] = await v.frame()
        await v.sleep(16.5 - v.t_s)
        out["gust"] = float(np.hypot(*(await v.telemetry()).wind_in_world[:2]))
        await v.sleep(16.0 + FaultParams().gust_s + 0.5 - v.t_s)
        out["after_gust"] = float(np.hypot(*(await v.telemetry()).wind_in_world[:2]))
        out["injected"] = [e["fault"] + ":" + e["action"] for e in v.injected]
        await v.close()
        return out

    out = asyncio.run(fly())
    assert out["airborne"] < 14.0, "the take-off took longer than the test allows for"
    assert out["battery"] < 0.5
    assert killed and 5.0 - 1e-6 <= killed[0] < 5.1
    assert out["injected"] == [
        "battery@50:1:start",
        "kill@5:start",
        "markers-hidden@14-15:start",
        "markers-hidden@14-15:end",
        "gust@16:start",
        "gust@16:end",
    ]
    assert not out["hidden"].truth.markers_visible.any()
    assert out["shown"].truth.markers_visible.any()
    assert out["gust"] > 10.0 and out["after_gust"] < 5.0


def test_fault_values_are_checked() -> None:
    with pytest.raises(ValueError, match="photo"):
        Fault(kind="blur-photo")
    with pytest.raises(ValueError, match="battery_frac"):
        Fault(kind="battery", battery_frac=1.5)
    with pytest.raises(ValueError, match="until_s"):
        Fault(kind="markers-hidden", t_s=5.0, until_s=4.0)
    with pytest.raises(ValueError, match="gust_m_s"):
        FaultParams(gust_m_s=0.0)
