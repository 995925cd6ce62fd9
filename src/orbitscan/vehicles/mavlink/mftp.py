"""Fetching a photo over MAVLink FTP (``mftp://[;comp=N]/path``, the URL form of MAVLink's
component metadata), through MAVSDK's Ftp plugin, on the same short leash as an HTTP fetch.

The camera names the file by a URL in CAMERA_IMAGE_CAPTURED.file_url; the component is the one
in the URL, else the camera's own. Only a plain absolute path is accepted (letters, digits,
``._-/``, no ``..``); the download goes to a private temporary folder and is refused past
``MavlinkParams.photo_max_bytes``; the whole fetch ends after ``photo_timeout_s``.
"""

from __future__ import annotations

import asyncio
import re
import tempfile
from pathlib import Path, PurePosixPath
from typing import Any

from orbitscan.vehicles.base import VehicleError
from orbitscan.vehicles.mavlink.params import MavlinkParams

__all__ = ["fetch_mftp", "parse_mftp_url"]

_URL = re.compile(r"mftp://(?:\[;comp=(\d{1,3})\])?(/[A-Za-z0-9._/-]{1,200})")


def parse_mftp_url(url: str, default_component: int) -> tuple[int, str]:
    """(component id, remote path) of an ``mftp://`` URL, else VehicleError.

    >>> parse_mftp_url("mftp://[;comp=100]/IMG_0001.jpg", 1)
    (100, '/IMG_0001.jpg')
    >>> parse_mftp_url("mftp:///fs/microsd/DCIM/1.jpg", 100)
    (100, '/fs/microsd/DCIM/1.jpg')
    """
    m = _URL.fullmatch(url)
    where = {"url": url[:200]}
    if m is None or ".." in PurePosixPath(m.group(2)).parts:
        raise VehicleError(
            "the camera's photo URL is not mftp://[;comp=N]/PATH with a plain path",
            action="capture_photo",
            params=where,
        )
    comp = int(m.group(1)) if m.group(1) else default_component
    if not 1 <= comp <= 255:
        raise VehicleError(f"component {comp} is not 1..255", action="capture_photo", params=where)
    return comp, m.group(2)


async def fetch_mftp(ftp: Any, url: str, params: MavlinkParams, default_component: int) -> bytes:
    """The file at ``url`` over MAVLink FTP (``ftp``: a MAVSDK FtpAsync of the system)."""
    comp, path = parse_mftp_url(url, default_component)
    where = {"url": url[:200]}

    async def download(folder: str) -> bytes:
        await ftp.set_target_compid(comp)
        async for _result, progress in ftp.download(path, folder, False):
            if int(getattr(progress, "total_bytes", 0)) > params.photo_max_bytes:
                raise VehicleError(
                    f"the photo is over {params.photo_max_bytes} bytes",
                    action="capture_photo",
                    params=where,
                )
        local = Path(folder) / PurePosixPath(path).name
        size = local.stat().st_size
        if size > params.photo_max_bytes:
            raise VehicleError(
                f"the photo is over {params.photo_max_bytes} bytes", action="capture_photo",
                params=where,
            )  # fmt: skip
        return local.read_bytes()

    from mavsdk.plugins.ftp import FtpError

    with tempfile.TemporaryDirectory(prefix="orbitscan-mftp-") as folder:
        try:
            return await asyncio.wait_for(download(folder), params.photo_timeout_s)
        except TimeoutError:
            raise VehicleError(
                f"no file within {params.photo_timeout_s:g} s over MAVLink FTP",
                action="capture_photo",
                params=where,
            ) from None
        except (FtpError, OSError) as exc:
            raise VehicleError(f"MAVLink FTP: {exc}", action="capture_photo", params=where) from exc
