"""The SITL renders its full-resolution stills off its loop (sitl/stills.py): while a 4000x3000
still renders, the simulated clock runs on and telemetry keeps coming, as from a real camera
beside the autopilot."""

from __future__ import annotations

from pymavlink import mavutil
from sitl_helpers import GCS_COMP, GCS_SYS, free_udp_port, wait_msg

from orbitscan.sitl import Sitl, SitlParams

mav = mavutil.mavlink


def test_telemetry_flows_while_a_full_resolution_still_renders() -> None:
    port = free_udp_port()
    with Sitl(params=SitlParams(port=port)) as s:  # the camera's full resolution
        conn = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{port}", source_system=GCS_SYS, source_component=GCS_COMP
        )
        try:
            wait_msg(conn, "HEARTBEAT", timeout_s=30)
            conn.mav.command_long_send(
                1, 100, mav.MAV_CMD_IMAGE_START_CAPTURE, 0, 0, 0, 1, 1, 0, 0, 0
            )
            attitude_ms: list[int] = []
            captured = None
            while captured is None:
                m = conn.recv_match(
                    type=["ATTITUDE", "CAMERA_IMAGE_CAPTURED"], blocking=True, timeout=120
                )
                assert m is not None, "no CAMERA_IMAGE_CAPTURED"
                if m.get_type() == "ATTITUDE" and m.get_srcComponent() == 1:
                    attitude_ms.append(int(m.time_boot_ms))
                elif m.get_type() == "CAMERA_IMAGE_CAPTURED":
                    captured = m
            assert captured.capture_result == 1 and s.photos_taken == 1
            # the vehicle's clock went on during the render: attitudes newer than the exposure
            # (by 0.1 s or more) came before the photo was announced
            later = [t for t in attitude_ms if t > captured.time_boot_ms + 100]
            assert len(later) >= 3, (captured.time_boot_ms, attitude_ms[-10:])
        finally:
            conn.close()
