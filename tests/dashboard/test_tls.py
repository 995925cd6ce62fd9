"""`--tls-cert/--tls-key`: the dashboard over HTTPS (a self-signed certificate made here)."""

from __future__ import annotations

import shutil
import ssl
import subprocess

import httpx
import pytest
from dashboard_helpers import ServedApp, fake_factory, free_port, short_config

from orbitscan.dashboard.server import create_app
from orbitscan.dashboard.serving import plan_serving
from orbitscan.dashboard.session import FlightSession

pytestmark = pytest.mark.skipif(shutil.which("openssl") is None, reason="no openssl")


@pytest.fixture(scope="module")
def cert(tmp_path_factory):
    d = tmp_path_factory.mktemp("tls")
    subprocess.run(
        ["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "2",
         "-subj", "/CN=127.0.0.1", "-addext", "subjectAltName=IP:127.0.0.1",
         "-keyout", str(d / "key.pem"), "-out", str(d / "cert.pem")],
        check=True, capture_output=True,
    )  # fmt: skip
    return d / "cert.pem", d / "key.pem"


def test_https_serves_the_guarded_dashboard(cert, tmp_path):
    cert_file, key_file = cert
    port = free_port()
    serving = plan_serving(host="127.0.0.1", port=port, tls_cert=cert_file, tls_key=key_file)
    assert serving.url == f"https://127.0.0.1:{port}/" and not serving.warnings
    session = FlightSession(short_config(tmp_path / "run"), vehicle_factory=fake_factory)
    served = ServedApp(create_app(session, guard=serving.guard), port, **serving.uvicorn_options)
    ctx = ssl.create_default_context(cafile=str(cert_file))  # trust exactly this certificate
    try:
        with httpx.Client(base_url=serving.url, verify=ctx) as c:
            token = {"X-Orbitscan-Token": serving.guard.token}
            assert c.get("/api/state", headers=token).json()["state"] == "idle"
            assert c.get("/api/state").status_code == 401
            # an http:// origin is foreign to an https:// dashboard
            r = c.get("/api/state", headers={**token, "Origin": f"http://127.0.0.1:{port}"})
            assert r.status_code == 403
            r = c.get("/api/state", headers={**token, "Origin": f"https://127.0.0.1:{port}"})
            assert r.status_code == 200
        with pytest.raises(httpx.HTTPError):  # plain HTTP to the TLS port gets no answer
            httpx.get(f"http://127.0.0.1:{port}/api/state", timeout=5)
    finally:
        served.stop()


def test_a_certificate_without_its_key_is_refused(cert, tmp_path):
    cert_file, _ = cert
    with pytest.raises(ValueError, match="not a certificate and its key"):
        plan_serving(host="127.0.0.1", port=8765, tls_cert=cert_file, tls_key=cert_file)
