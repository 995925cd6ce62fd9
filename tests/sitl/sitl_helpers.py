"""What the SITL tests share: a free loopback UDP port and waiting for one MAVLink message."""

from __future__ import annotations

import socket
import time
from typing import Any

GCS_SYS, GCS_COMP = 245, 190  # the test ground station's system and component ids


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wait_msg(
    conn: Any, kind: str, cond: Any = None, timeout_s: float = 5.0, component: int | None = 1
) -> Any:
    """The first ``kind`` message from ``component`` (the autopilot by default; None: any)
    for which ``cond`` holds."""
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        m = conn.recv_match(type=kind, blocking=True, timeout=0.2)
        if m is None or (component is not None and m.get_srcComponent() != component):
            continue
        if cond is None or cond(m):
            return m
    raise AssertionError(f"no {kind} within {timeout_s} s")
