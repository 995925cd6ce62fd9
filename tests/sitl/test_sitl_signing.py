"""`orbitscan sitl --signing-key` as a subprocess: it signs what it sends and rejects what is not
signed; through the signing relay (MavlinkParams.signing_key, as `fly --signing-key`) MAVSDK
reads its telemetry, takes off and lands; an unsigned ground station's commands are ignored, and
a relay with another key hears no autopilot and says why; `mission download --signing-key`
reads its (empty) mission."""

from __future__ import annotations

import asyncio
import hashlib
import json
import re
import time
from pathlib import Path
from typing import Any

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mav2
from sitl_helpers import GCS_COMP, GCS_SYS, wait_msg
from sitl_process import SitlProcess, sitl_process

from orbitscan.cli import main
from orbitscan.vehicles.base import VehicleError
from orbitscan.vehicles.mavlink import MavlinkParams, MavlinkVehicle

KEY = hashlib.sha256(b"orbitscan sitl signing test").digest()
ARM, ARMED_FLAG = 400, mav2.MAV_MODE_FLAG_SAFETY_ARMED


def _unsigned_gcs(sitl: SitlProcess) -> Any:
    conn = mavutil.mavlink_connection(
        f"udpin:127.0.0.1:{sitl.port}", source_system=GCS_SYS, source_component=GCS_COMP
    )
    conn.mav = mav2.MAVLink(conn, srcSystem=GCS_SYS, srcComponent=GCS_COMP)
    conn.mav.robust_parsing = True
    conn.WIRE_PROTOCOL_VERSION, conn.first_byte = "2.0", False
    return conn


def _rejections(sitl: SitlProcess) -> list[str]:
    return [line for line in sitl.stderr if "SITL signing:" in line and "rejected" in line]


def _unsigned_commands_are_ignored(sitl: SitlProcess) -> None:
    conn = _unsigned_gcs(sitl)
    try:
        hb = wait_msg(conn, "HEARTBEAT", timeout_s=30.0)
        assert hb._header.incompat_flags & mav2.MAVLINK_IFLAG_SIGNED  # the SITL signs
        acks = []
        t_end = time.monotonic() + 15.0
        while not _rejections(sitl) and time.monotonic() < t_end:
            conn.mav.command_long_send(1, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0)
            ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.5)
            if ack is not None:
                acks.append(ack)
        assert _rejections(sitl), "the SITL never said it rejected the unsigned commands"
        hb = wait_msg(conn, "HEARTBEAT")
        assert not acks and not hb.base_mode & ARMED_FLAG
    finally:
        conn.close()


async def _refused_with_another_key(sitl: SitlProcess) -> str:
    params = MavlinkParams(signing_key=hashlib.sha256(b"not it").digest(), connect_timeout_s=3.0)
    with pytest.raises(VehicleError) as err:
        await MavlinkVehicle.connect(sitl.mavsdk_url, params)
    return str(err.value)


async def _fly_signed(sitl: SitlProcess) -> dict[str, Any]:
    params = MavlinkParams(signing_key=KEY, connect_timeout_s=30.0)
    veh = await MavlinkVehicle.connect(sitl.mavsdk_url, params)
    try:
        out: dict[str, Any] = {"start": await veh.telemetry()}
        await veh.takeoff(2.0)
        out["flying"] = await veh.telemetry()
        await veh.land()
        out["landed"] = await veh.telemetry()
        assert veh._relay is not None
        out["counts"] = veh._relay.counts()
    finally:
        await veh.close()
    return out


def test_a_signed_sitl_flies_through_the_relay_and_ignores_unsigned_commands(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    key_file = tmp_path / "signing.key"
    key_file.write_text(KEY.hex() + "\n")
    with sitl_process("--signing-key", str(key_file), "--no-camera", duration_s=90.0) as sitl:
        _unsigned_commands_are_ignored(sitl)
        refusal = asyncio.run(_refused_with_another_key(sitl))
        out = asyncio.run(_fly_signed(sitl))
        signed = ["--connect", sitl.mavsdk_url, "--signing-key", str(key_file), "--json"]
        back = tmp_path / "back.plan"
        assert main(["mission", "download", str(back), *signed]) == 0  # the mission verbs too
        downloaded = json.loads(capsys.readouterr().out)
    assert downloaded["downloaded"] == 0 and back.is_file(), downloaded  # the SITL holds none
    assert "no autopilot heartbeat" in refusal and "0 verified from it" in refusal, refusal
    assert re.search(r"[1-9]\d* badly signed dropped", refusal), refusal
    start, flying, landed, counts = out["start"], out["flying"], out["landed"], out["counts"]
    assert not start.armed and start.height_agl_m < 0.3
    assert flying.armed and flying.in_air and flying.height_agl_m > 1.5
    assert not landed.armed and landed.height_agl_m < 0.3
    assert counts.to_vehicle > 0 and counts.from_vehicle > 100, counts
    assert counts.dropped_unsigned == 0 and counts.dropped_bad_signature == 0, counts
