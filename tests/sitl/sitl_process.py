"""`orbitscan sitl` as a subprocess for the tests: started on free loopback ports, stopped by
the test that started it."""

from __future__ import annotations

import socket
import subprocess
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

from sitl_helpers import free_udp_port


def free_tcp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass(frozen=True)
class SitlProcess:
    proc: subprocess.Popen[str]
    port: int  # the ground station's UDP port
    http_port: int  # photos and video
    banner: str  # the first line it printed
    stderr: list[str]  # every later line, read as it comes (a full pipe would stall the SITL)

    @property
    def mavsdk_url(self) -> str:
        return f"udpin://127.0.0.1:{self.port}"

    @property
    def http(self) -> str:
        return f"http://127.0.0.1:{self.http_port}"


@contextmanager
def sitl_process(*args: str, duration_s: float = 120.0) -> Iterator[SitlProcess]:
    """Run ``orbitscan sitl ARGS`` (low-resolution photos unless ARGS say otherwise)."""
    port, http_port = free_udp_port(), free_tcp_port()
    cmd = [sys.executable, "-m", "orbitscan", "sitl", "--port", str(port)]
    cmd += ["--video-port", str(http_port), "--duration", str(duration_s)]
    if "--still-size" not in args:
        cmd += ["--still-size", "320x240"]
    proc = subprocess.Popen(cmd + list(args), stderr=subprocess.PIPE, text=True)
    lines: list[str] = []
    try:
        assert proc.stderr is not None
        banner = proc.stderr.readline()
        assert "sitl:" in banner, banner + proc.stderr.read()
        reader = threading.Thread(target=_drain, args=(proc.stderr, lines), daemon=True)
        reader.start()
        yield SitlProcess(proc=proc, port=port, http_port=http_port, banner=banner, stderr=lines)
    finally:
        still_running = proc.poll() is None
        proc.terminate()
        try:
            proc.wait(15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
        # shown by pytest with a failing test: why the SITL went quiet, if it said
        state = "running until stopped" if still_running else f"exited {proc.returncode} by itself"
        print(f"SITL ({state}) said:\n" + "".join(lines[-60:]), file=sys.stderr)


def _drain(stream: object, into: list[str]) -> None:
    for line in stream:  # type: ignore[attr-defined]
        into.append(line)
