"""Fetching a camera's photo: http(s) from loopback or a named host only, no redirects, a size
cap, and a thread that ends by the deadline (a local HTTP server on a free port)."""

from __future__ import annotations

import http.server
import threading
import time
from collections.abc import Iterator

import pytest

from orbitscan.vehicles.base import VehicleError
from orbitscan.vehicles.mavlink.fetch import check_photo_url, fetch_photo

BODY = b"\xff\xd8" + b"x" * 300_000 + b"\xff\xd9"


class Handler(http.server.BaseHTTPRequestHandler):
    def log_message(self, *args: object) -> None:
        pass

    def do_GET(self) -> None:
        if self.path == "/redirect":
            self.send_response(302)
            self.send_header("Location", "file:///etc/passwd")
            self.end_headers()
        elif self.path == "/slow":
            self.send_response(200)
            self.end_headers()
            for _ in range(60):  # a byte a tenth of a second: never done within the timeout
                try:
                    self.wfile.write(b"x")
                    self.wfile.flush()
                except OSError:
                    return
                time.sleep(0.1)
        else:
            self.send_response(200)
            self.send_header("Content-Length", str(len(BODY)))
            self.end_headers()
            self.wfile.write(BODY)


@pytest.fixture()
def server() -> Iterator[str]:
    srv = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    srv.daemon_threads = True
    t = threading.Thread(target=srv.serve_forever, daemon=True)
    t.start()
    try:
        yield f"http://127.0.0.1:{srv.server_address[1]}"
    finally:
        srv.shutdown()
        srv.server_close()


def test_a_loopback_photo_is_fetched(server: str) -> None:
    assert fetch_photo(f"{server}/IMG_1.jpg", max_bytes=1 << 20, timeout_s=5.0) == BODY


@pytest.mark.parametrize(
    "url",
    ["file:///etc/passwd", "ftp://127.0.0.1/x.jpg", "http://192.0.2.7/x.jpg", "http:///x.jpg"],
)
def test_other_schemes_and_hosts_are_refused(url: str) -> None:
    with pytest.raises(VehicleError, match="capture_photo"):
        fetch_photo(url, max_bytes=1 << 20, timeout_s=1.0)


def test_a_named_camera_host_is_allowed() -> None:
    assert check_photo_url("http://192.0.2.7/x.jpg", ("192.0.2.7",)) == "192.0.2.7"


def test_redirects_are_not_followed_and_big_photos_refused(server: str) -> None:
    with pytest.raises(VehicleError, match="HTTP 302"):
        fetch_photo(f"{server}/redirect", max_bytes=1 << 20, timeout_s=5.0)
    with pytest.raises(VehicleError, match="over the limit"):
        fetch_photo(f"{server}/IMG_1.jpg", max_bytes=100_000, timeout_s=5.0)


def test_a_trickling_download_ends_by_its_deadline(server: str) -> None:
    done = threading.Event()
    error: list[Exception] = []

    def fetch() -> None:
        try:
            fetch_photo(f"{server}/slow", max_bytes=1 << 20, timeout_s=1.0)
        except VehicleError as exc:
            error.append(exc)
        done.set()

    thread = threading.Thread(target=fetch, daemon=True)
    thread.start()
    thread.join(timeout=4.0)  # generous: the server trickles for 6 s
    assert not thread.is_alive() and done.is_set()
    assert "within 1 s" in str(error[0])
