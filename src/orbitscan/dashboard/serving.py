"""How `orbitscan dashboard` is served: the guard, TLS options, the URL to open and its QR code."""

from __future__ import annotations

import ssl
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from orbitscan.dashboard.guard import Guard, new_token

__all__ = ["Serving", "plan_serving", "qr_text"]


@dataclass(frozen=True, kw_only=True, slots=True)
class Serving:
    """What the CLI needs to serve the dashboard and tell the operator where it is."""

    guard: Guard
    url: str  # the URL to open (with ``#token=`` beyond loopback)
    uvicorn_options: dict[str, Any]
    warnings: tuple[str, ...]


def _url_host(host: str) -> str:
    h = host.strip("[]")
    return f"[{h}]" if ":" in h else h


def plan_serving(
    *,
    host: str,
    port: int,
    token: str | None = None,
    viewers: bool = False,
    allow_origins: tuple[str, ...] = (),
    tls_cert: Path | None = None,
    tls_key: Path | None = None,
) -> Serving:
    """The guard and options of one server; bad combinations raise ``ValueError``.

    Beyond loopback the page is not given the token: the operator opens the printed URL, whose
    fragment (never sent to a server) carries it. Plain HTTP beyond loopback is allowed with a
    warning (the token and video cross the network in clear).

    >>> s = plan_serving(host="127.0.0.1", port=8765, token="t" * 20)
    >>> s.url, s.warnings
    ('http://127.0.0.1:8765/', ())
    >>> s = plan_serving(host="0.0.0.0", port=8765, token="t" * 20)
    >>> s.url.endswith(":8765/#token=" + "t" * 20), len(s.warnings)
    (True, 1)
    """
    if (tls_cert is None) != (tls_key is None):
        raise ValueError("--tls-cert and --tls-key go together")
    # JPEG frames do not deflate: compressing them per viewer only cost the flight's CPU
    options: dict[str, Any] = {"ws_per_message_deflate": False}
    scheme = "http"
    if tls_cert is not None and tls_key is not None:
        for flag, path in (("--tls-cert", tls_cert), ("--tls-key", tls_key)):
            if not Path(path).is_file():
                raise ValueError(f"{flag} {path}: no such file")
        try:  # a wrong pair fails here with one line, not inside uvicorn's start-up
            ssl.create_default_context(ssl.Purpose.CLIENT_AUTH).load_cert_chain(tls_cert, tls_key)
        except (ssl.SSLError, OSError) as exc:
            raise ValueError(
                f"--tls-cert/--tls-key: not a certificate and its key ({exc})"
            ) from exc
        options.update(ssl_certfile=str(tls_cert), ssl_keyfile=str(tls_key))
        scheme = "https"
    guard = Guard(
        token=token if token is not None else new_token(),
        port=port,
        host=host,
        scheme=scheme,
        viewers=viewers,
        allow_origins=allow_origins,
    )
    warnings: list[str] = []
    if guard.loopback:
        url = f"{scheme}://{_url_host(host)}:{port}/"
    else:
        shown = host
        if host.strip("[]") in ("0.0.0.0", "::"):
            lan = sorted(h.rsplit(":", 1)[0] for h in guard.hosts
                         if h[0].isdigit() and not h.startswith(("127.", "0.")))  # fmt: skip
            shown = lan[0] if lan else "localhost"
        url = f"{scheme}://{_url_host(shown)}:{port}/#token={guard.token}"
        if scheme == "http":
            warnings.append(
                f"plain HTTP on {host}: the token and the video cross the network unencrypted; "
                "give --tls-cert and --tls-key to serve HTTPS"
            )
    if viewers:
        warnings.append("--viewers: anyone who can reach the port may watch (not control)")
    return Serving(guard=guard, url=url, uvicorn_options=options, warnings=tuple(warnings))


def qr_text(url: str) -> str:
    """``url`` as a QR code in text (two rows of modules per line), for a phone to scan."""
    import io

    import qrcode

    qr = qrcode.QRCode(border=2, error_correction=qrcode.constants.ERROR_CORRECT_L)
    qr.add_data(url)
    qr.make(fit=True)
    out = io.StringIO()
    qr.print_ascii(out=out, invert=True)
    return out.getvalue()
