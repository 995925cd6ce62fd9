"""Photos over MAVLink FTP: the SITL camera's FTP server (sitl/ftp.py) and the client's mftp://
fetch through MAVSDK's Ftp plugin (vehicles/mavlink/mftp.py); the lens read from the camera."""

from __future__ import annotations

import asyncio
import socket
import struct
from pathlib import Path
from types import SimpleNamespace as NS
from typing import Any

import cv2
import numpy as np
import pytest

from orbitscan.io.cameras import find_camera
from orbitscan.sitl import Sitl, SitlParams
from orbitscan.sitl.ftp import FtpServer
from orbitscan.vehicles.base import VehicleError
from orbitscan.vehicles.mavlink import MavlinkVehicle
from orbitscan.vehicles.mavlink.mftp import parse_mftp_url

_HEAD = struct.Struct("<HBBBBBxI")


class Wire:
    """Records the FILE_TRANSFER_PROTOCOL replies (seq, session, opcode, size, req, data)."""

    def __init__(self) -> None:
        self.replies: list[tuple[int, int, int, int, int, bytes]] = []

    def file_transfer_protocol_send(self, _net: int, _sys: int, _comp: int, payload: Any) -> None:
        b = bytes(payload)
        seq, session, opcode, size, req, _burst, _offset = _HEAD.unpack_from(b)
        self.replies.append((seq, session, opcode, size, req, b[12 : 12 + size]))


def request(server: FtpServer, seq: int, opcode: int, *, session: int = 0, offset: int = 0,
            data: bytes = b"", size: int | None = None) -> None:  # fmt: skip
    n = len(data) if size is None else size
    payload = (_HEAD.pack(seq, session, opcode, n, 0, 0, offset) + data).ljust(251, b"\x00")
    server.handle(
        NS(payload=list(payload), get_srcSystem=lambda: 245, get_srcComponent=lambda: 190)
    )


def test_ftp_server_reads_a_still_and_refuses_the_rest(tmp_path: Path) -> None:
    content = bytes(range(256)) * 3  # 768 bytes: four reads of at most 239
    (tmp_path / "IMG_0001.jpg").write_bytes(content)
    wire = Wire()
    server = FtpServer(tmp_path, wire)
    request(server, 10, 4, data=b"/IMG_0001.jpg")  # OpenFileRO
    seq, session, opcode, size, req, data = wire.replies[-1]
    assert (seq, opcode, req, size) == (11, 128, 4, 4)
    assert struct.unpack("<I", data)[0] == len(content)
    got = b""
    while True:
        request(server, 20, 5, session=session, offset=len(got), size=239)  # ReadFile
        _, _, opcode, _, _, data = wire.replies[-1]
        if opcode == 129:
            assert data == bytes([6])  # EOF
            break
        got += data
    assert got == content
    for path in (b"/../etc/passwd", b"/nope.jpg", b"/sub/IMG_0001.jpg"):
        request(server, 30, 4, data=path)
        assert wire.replies[-1][2:] == (129, 1, 4, bytes([10]))  # NAK FileNotFound
    request(server, 40, 8, data=b"/IMG_0001.jpg")  # RemoveFile
    assert wire.replies[-1][2] == 129 and wire.replies[-1][5] == bytes([9])  # FileProtected
    request(server, 50, 1, session=session)  # TerminateSession
    assert wire.replies[-1][2] == 128
    request(server, 60, 5, session=session, size=10)
    assert wire.replies[-1][5] == bytes([4])  # InvalidSession after it


def test_mftp_urls_are_plain_paths() -> None:
    assert parse_mftp_url("mftp://[;comp=100]/IMG_0001.jpg", 1) == (100, "/IMG_0001.jpg")
    for bad in ("mftp://[;comp=100]/../x.jpg", "mftp://host/x.jpg", "mftp://[;comp=999]/x.jpg",
                "mftp:///a b.jpg"):  # fmt: skip
        with pytest.raises(VehicleError):
            parse_mftp_url(bad, 100)


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_a_camera_protocol_photo_over_mavlink_ftp() -> None:
    params = SitlParams(port=free_udp_port(), still_size=(320, 240), photo_urls="mftp")
    with Sitl(params=params) as s:

        async def go() -> None:
            v = await MavlinkVehicle.connect(f"udpin://127.0.0.1:{params.port}")
            try:
                photo = await v.capture_photo()
            finally:
                await v.close()
            assert v.captures[-1]["file_url"] == "mftp://[;comp=100]/IMG_0001.jpg"
            assert photo.jpeg is not None and photo.image.shape == (240, 320, 3)
            assert s._media_dir is not None
            on_camera = (s._media_dir / "IMG_0001.jpg").read_bytes()
            assert photo.jpeg == on_camera  # the file itself, byte for byte
            decoded = cv2.imdecode(np.frombuffer(photo.jpeg, np.uint8), cv2.IMREAD_COLOR)
            assert decoded is not None
            # the lens is the camera's own (CAMERA_INFORMATION), not MavlinkParams.camera's
            # default (phantom4pro): the SITL flies the scene's phantom4
            lens = find_camera(s.scene.camera).intrinsics.scaled(320, 240)
            assert v.params.camera != s.scene.camera
            assert photo.intrinsics.fx == pytest.approx(lens.fx, rel=1e-4)
            assert v._video_intrinsics(640, 480).fx == pytest.approx(
                find_camera(s.scene.camera).intrinsics.cropped_to_aspect(640, 480).fx, rel=1e-4
            )

        asyncio.run(asyncio.wait_for(go(), 120.0))
