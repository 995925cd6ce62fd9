"""Fetching a photo from the URL a MAVLink camera reports, on a short leash.

A camera's CAMERA_IMAGE_CAPTURED names any URL it likes; the ground station fetches only
``http``/``https`` from loopback or a host given in ``MavlinkParams.camera_hosts`` (no
``file://``, no redirects, no proxies), reads at most ``photo_max_bytes`` and gives up after
``photo_timeout_s`` in all: the deadline is the socket timeout of every receive inside the
reading thread, so the thread ends by itself when it passes (an ``asyncio.wait_for`` around an
executor would leave the thread reading on).
"""

from __future__ import annotations

import asyncio
import http.client
import ipaddress
import time
from urllib.parse import urlsplit

from orbitscan.vehicles.base import VehicleError
from orbitscan.vehicles.mavlink.params import MavlinkParams

__all__ = ["check_photo_url", "fetch_photo", "fetch_photo_async"]

_CHUNK = 1 << 16


def check_photo_url(url: str, allowed_hosts: tuple[str, ...] = ()) -> str:
    """The URL's host when the ground station may fetch it, else VehicleError.

    >>> check_photo_url("http://127.0.0.1:8080/IMG_1.jpg")
    '127.0.0.1'
    >>> check_photo_url("file:///etc/passwd")
    Traceback (most recent call last):
    ...
    orbitscan.vehicles.base.VehicleError: capture_photo: the camera's photo URL ...
    """
    parts = urlsplit(url)
    host = (parts.hostname or "").lower()
    where = {"url": url[:200]}
    if parts.scheme not in ("http", "https") or not host:
        raise VehicleError(
            f"the camera's photo URL {url[:80]!r} is not http(s)://HOST/...; only http and "
            "https are fetched",
            action="capture_photo",
            params=where,
        )
    if host == "localhost" or host in {h.lower() for h in allowed_hosts}:
        return host
    try:
        loopback = ipaddress.ip_address(host).is_loopback
    except ValueError:
        loopback = False
    if not loopback:
        raise VehicleError(
            f"the camera's photo URL names host {host!r}; fetched are loopback and the camera "
            "hosts given (MavlinkParams.camera_hosts)",
            action="capture_photo",
            params=where,
        )
    return host


def fetch_photo(
    url: str, *, allowed_hosts: tuple[str, ...] = (), max_bytes: int, timeout_s: float
) -> bytes:
    """The photo's bytes (blocking; run it in an executor). VehicleError on any refusal.

    Every socket operation waits at most what is left of ``timeout_s``, and the body is read
    one receive at a time, so the call returns (or raises) by the deadline.
    """
    check_photo_url(url, allowed_hosts)
    parts = urlsplit(url)
    where = {"url": url[:200]}
    deadline = time.monotonic() + timeout_s
    kind = http.client.HTTPSConnection if parts.scheme == "https" else http.client.HTTPConnection
    conn = kind(parts.hostname or "", parts.port, timeout=timeout_s)
    path = (parts.path or "/") + (f"?{parts.query}" if parts.query else "")
    try:
        conn.request("GET", path)
        response = conn.getresponse()
        if response.status != 200:
            raise VehicleError(
                f"the camera answered HTTP {response.status} {response.reason} (redirects are "
                "not followed)",
                action="capture_photo",
                params=where,
            )
        length = response.getheader("Content-Length")
        if length is not None and length.isdigit() and int(length) > max_bytes:
            raise VehicleError(
                f"the photo is {int(length)} bytes, over the limit of {max_bytes}",
                action="capture_photo",
                params=where,
            )
        chunks: list[bytes] = []
        size = 0
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError
            if conn.sock is not None:
                conn.sock.settimeout(left)
            chunk = response.read1(_CHUNK)
            if not chunk:
                return b"".join(chunks)
            size += len(chunk)
            if size > max_bytes:
                raise VehicleError(
                    f"the photo is over the limit of {max_bytes} bytes",
                    action="capture_photo",
                    params=where,
                )
            chunks.append(chunk)
    except VehicleError:
        raise
    except TimeoutError:
        raise VehicleError(
            f"the photo did not arrive within {timeout_s:g} s", action="capture_photo", params=where
        ) from None
    except (http.client.HTTPException, OSError, ValueError) as exc:
        raise VehicleError(
            f"cannot fetch the photo: {exc}", action="capture_photo", params=where
        ) from exc
    finally:
        conn.close()


async def fetch_photo_async(url: str, params: MavlinkParams) -> bytes:
    """:func:`fetch_photo` with ``params``' hosts, size cap and timeout, in the default executor."""
    check_photo_url(url, params.camera_hosts)  # refused before any thread starts
    loop = asyncio.get_running_loop()
    return await loop.run_in_executor(
        None,
        lambda: fetch_photo(
            url,
            allowed_hosts=params.camera_hosts,
            max_bytes=params.photo_max_bytes,
            timeout_s=params.photo_timeout_s,
        ),
    )
