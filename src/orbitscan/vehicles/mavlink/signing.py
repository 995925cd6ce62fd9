"""MAVLink 2 message signing for MAVSDK, which has none: a loopback relay that signs what the
ground station sends and lets through only what the vehicle signed, and the key file.

:class:`SigningRelay` listens on a free UDP port of 127.0.0.1 for MAVSDK
(``SigningRelay.mavsdk_url``) and opens the vehicle's URL with pymavlink. Each message from
MAVSDK is packed again, signed, with its own source system, component and sequence number
(pymavlink's signing: SHA-256 over the key and the frame, a 48-bit timestamp in 10 us since
2015, the relay's link id). Each message from the vehicle must carry a valid signature, checked
by pymavlink (the key, and a timestamp newer than the last of its stream, a stream being link
id, system and component; a new stream at most a minute behind the relay's clock); it is then
passed on unchanged, signature included (MAVSDK's parser reads signed frames and ignores the
signature). Unsigned and badly signed messages are dropped and counted (:class:`RelayCounts`).
The relay runs in its own thread; :meth:`SigningRelay.stop` ends it and closes both ends.

The key file (:func:`load_signing_key`) holds the 32-byte secret as 64 hex digits, or one line
``passphrase:TEXT``, the key then being SHA-256 of TEXT (UTF-8), as MAVProxy's
``signing setup TEXT`` and Mission Planner derive it.
"""

from __future__ import annotations

import hashlib
import logging
import re
import select
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = [
    "KEY_FORMATS",
    "RelayCounts",
    "SigningRelay",
    "load_signing_key",
    "pymavlink_device",
    "setup_signing",
]

log = logging.getLogger(__name__)

KEY_FORMATS = (
    "a file holding the 32-byte key as 64 hex digits, or one line passphrase:TEXT (the key is "
    "SHA-256 of TEXT, as MAVProxy's `signing setup` and Mission Planner derive it)"
)
_MAX_KEY_FILE_BYTES = 4096
_HEX_KEY = re.compile(r"[0-9a-fA-F]{64}")
_PASSPHRASE = "passphrase:"


def load_signing_key(path: str | Path) -> bytes:
    """The 32-byte signing key in the file at ``path`` (formats: :data:`KEY_FORMATS`).

    Raises ValueError in one line, ``PATH: what is wrong; accepted: ...``, for a missing or
    unreadable file, a malformed one, or an all-zero key (which means "signing off" in
    MAVLink). The file's content is never quoted in a message.

    >>> import tempfile, os
    >>> with tempfile.NamedTemporaryFile("w", suffix=".key", delete=False) as f:
    ...     _ = f.write("passphrase:correct horse\\n")
    >>> load_signing_key(f.name) == hashlib.sha256(b"correct horse").digest()
    True
    >>> os.unlink(f.name)
    """
    p = Path(path)

    def refuse(what: str) -> ValueError:
        return ValueError(f"{p}: {what}; accepted: {KEY_FORMATS}")

    try:
        with p.open("rb") as f:
            raw = f.read(_MAX_KEY_FILE_BYTES + 1)
    except OSError as exc:
        raise refuse(f"cannot be read ({exc.strerror or type(exc).__name__})") from None
    if len(raw) > _MAX_KEY_FILE_BYTES:
        raise refuse(f"is over {_MAX_KEY_FILE_BYTES} bytes, too large for a key file")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise refuse("is not text (a binary key file is not read)") from None
    body = text.strip()
    if body.lower().startswith(_PASSPHRASE):
        phrase = body[len(_PASSPHRASE) :].strip()
        if not phrase:
            raise refuse("holds an empty passphrase")
        if "\n" in phrase or "\r" in phrase:
            raise refuse("holds a passphrase of more than one line")
        return hashlib.sha256(phrase.encode("utf-8")).digest()
    if not body:
        raise refuse("is empty")
    if _HEX_KEY.fullmatch(body) is None:
        hexish = re.fullmatch(r"[0-9a-fA-F]+", body) is not None
        what = f"{len(body)} hex digits, not 64" if hexish else "neither 64 hex digits nor"
        raise refuse(what if hexish else f"holds {what} a passphrase: line")
    key = bytes.fromhex(body)
    if not any(key):
        raise refuse("holds the all-zero key, which means signing off")
    return key


def pymavlink_device(url: str) -> tuple[str, int]:
    """A MAVSDK connection URL as pymavlink's ``(device, baud)``.

    >>> pymavlink_device("udpin://0.0.0.0:14540"), pymavlink_device("serial:///dev/ttyACM0:57600")
    (('udpin:0.0.0.0:14540', 115200), ('/dev/ttyACM0', 57600))
    """
    scheme, sep, rest = url.strip().partition("://")
    names = {"udpin": "udpin", "udp": "udpin", "udpout": "udpout", "tcpout": "tcp", "tcp": "tcp",
             "tcpin": "tcpin"}  # fmt: skip
    if sep and scheme in names and re.fullmatch(r"[^/\s:]*:\d{1,5}", rest):
        host = rest if not rest.startswith(":") else "0.0.0.0" + rest  # MAVSDK's udp://:PORT
        return f"{names[scheme]}:{host}", 115200
    if sep and scheme == "serial":
        device, _, baud = rest.rpartition(":")
        if device and baud.isdigit():
            return device, int(baud)
    raise ValueError(
        f"{url[:80]}: a signed link takes udpin://HOST:PORT, udpout://HOST:PORT, udp://, "
        "tcpout://HOST:PORT, tcpin://HOST:PORT or serial://DEVICE:BAUD"
    )


def setup_signing(conn: Any, key: bytes, *, on_reject: Callable[[], None] | None = None) -> None:
    """Sign everything ``conn`` (a pymavlink connection) sends with ``key``, and accept only
    messages signed with it: unsigned and badly signed ones come out of its parser as
    BAD_DATA ("Invalid signature"), counted in ``conn.mav.signing.reject_count``.

    A message whose signature fails no longer moves its stream's timestamp on (pymavlink
    records the timestamp before it checks the signature: one forged frame dated in the future
    would otherwise make every genuine one after it "old").
    """
    conn.setup_signing(key, sign_outgoing=True, allow_unsigned_callback=_reject(on_reject))
    conn.mav.robust_parsing = True  # a rejected message is BAD_DATA, not an exception
    mav = conn.mav
    check = mav.check_signature

    def checked(msgbuf: bytearray, src_system: int, src_component: int) -> bool:
        stamps = mav.signing.stream_timestamps
        stream = (msgbuf[-13], src_system, src_component)
        before = stamps.get(stream)
        ok = bool(check(msgbuf, src_system, src_component))
        if not ok:
            if before is None:
                stamps.pop(stream, None)
            else:
                stamps[stream] = before
        return ok

    mav.check_signature = checked


def _reject(on_reject: Callable[[], None] | None) -> Callable[[Any, int], bool]:
    def allow_unsigned(mav: Any, msg_id: int) -> bool:
        if on_reject is not None:
            on_reject()
        return False

    return allow_unsigned


@dataclass(frozen=True, kw_only=True, slots=True)
class RelayCounts:
    """What the relay passed and dropped since it started (messages)."""

    to_vehicle: int  # from MAVSDK, signed and sent
    from_vehicle: int  # from the vehicle, signature valid, passed to MAVSDK
    dropped_unsigned: int  # from the vehicle without a signature
    dropped_bad_signature: int  # from the vehicle, signed with another key, or replayed
    dropped_unsignable: int  # from MAVSDK, of a message id pymavlink does not know
    dropped_corrupt: int  # bad CRC or framing, either side

    def line(self) -> str:
        """One line for a message: what passed and what was dropped."""
        return (
            f"signing relay: {self.to_vehicle} signed to the vehicle, {self.from_vehicle} "
            f"verified from it, {self.dropped_unsigned} unsigned and "
            f"{self.dropped_bad_signature} badly signed dropped"
            + (
                f", {self.dropped_unsignable} unknown to pymavlink"
                if self.dropped_unsignable
                else ""
            )
        )


class SigningRelay:
    """MAVSDK on loopback <-> the vehicle, signed (see the module's docstring).

    ``key``: the 32-byte secret. ``vehicle_url``: the MAVSDK URL of the vehicle
    (udpin/udpout/udp/tcpout/tcpin/serial). ``link_id``: the MAVLink signing link id of the
    relay's messages (0-255; the vehicle keeps a timestamp per link id, system and component).
    Use as a context manager or :meth:`start` / :meth:`stop`.
    """

    def __init__(self, vehicle_url: str, key: bytes, *, link_id: int = 0) -> None:
        if len(key) != 32:
            raise ValueError(f"key must be 32 bytes, got {len(key)}")
        if not 0 <= link_id <= 255:
            raise ValueError(f"link_id must be in 0..255, got {link_id}")
        self.vehicle_url = vehicle_url
        self._device = pymavlink_device(vehicle_url)
        self._key = key
        self._link_id = link_id
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._gcs: Any = None
        self._vehicle: Any = None
        self._signing: Any = None  # the vehicle side's pymavlink signing state (its counts)
        self._n = {"to": 0, "from": 0, "unsignable": 0, "corrupt": 0}
        self._told, self._dropped_told = -float("inf"), 0
        self.port = 0

    @property
    def mavsdk_url(self) -> str:
        """Where MAVSDK connects: ``udpout://127.0.0.1:PORT`` (MAVSDK sends first)."""
        if not self.port:
            raise RuntimeError("the signing relay is not started")
        return f"udpout://127.0.0.1:{self.port}"

    def start(self) -> SigningRelay:
        """Bind the loopback port, open the vehicle's link, start the thread."""
        from pymavlink import mavutil
        from pymavlink.dialects.v20 import all as dialect

        if self._thread is not None:
            raise RuntimeError("this signing relay was already started")
        device, baud = self._device
        gcs = mavutil.mavlink_connection("udpin:127.0.0.1:0")
        try:
            vehicle = mavutil.mavlink_connection(device, baud=baud)
        except Exception:
            gcs.close()
            raise
        for conn in (gcs, vehicle):  # MAVLink 2 (signing needs it) of every dialect, per link
            conn.mav = dialect.MAVLink(conn, srcSystem=0, srcComponent=0)
            conn.mav.robust_parsing = True
            conn.WIRE_PROTOCOL_VERSION = "2.0"
            conn.first_byte = False  # no switch of pymavlink's global dialect
        setup_signing(vehicle, self._key)
        vehicle.mav.signing.link_id = self._link_id
        self._signing = vehicle.mav.signing
        self._gcs, self._vehicle = gcs, vehicle
        self.port = int(gcs.port.getsockname()[1])
        self._thread = threading.Thread(
            target=self._run, name="orbitscan-signing-relay", daemon=True
        )
        self._thread.start()
        log.info("signing relay on 127.0.0.1:%d for %s", self.port, self.vehicle_url)
        return self

    def stop(self, timeout_s: float = 2.0) -> None:
        """End the thread and close both ends (idempotent)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout_s)
        for conn in (self._gcs, self._vehicle):
            if conn is not None:
                conn.close()
        self._gcs = self._vehicle = None

    def __enter__(self) -> SigningRelay:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def counts(self) -> RelayCounts:
        """The counts so far, or at the stop (each figure a snapshot, read from any thread)."""
        sig = self._signing
        bad = int(sig.badsig_count) if sig is not None else 0
        rejected = int(sig.reject_count) if sig is not None else 0
        n = dict(self._n)
        return RelayCounts(
            to_vehicle=n["to"],
            from_vehicle=n["from"],
            dropped_unsigned=max(rejected - bad, 0),
            dropped_bad_signature=bad,
            dropped_unsignable=n["unsignable"],
            dropped_corrupt=n["corrupt"],
        )

    # --- the thread ---------------------------------------------------------------------------
    def _run(self) -> None:
        gcs, vehicle = self._gcs, self._vehicle
        fds = [gcs.fd, vehicle.fd]
        try:
            while not self._stop.is_set():
                ready, _, _ = select.select(fds, [], [], 0.1)
                if gcs.fd in ready:
                    self._drain(gcs, self._to_vehicle)
                if vehicle.fd in ready:
                    self._drain(vehicle, self._from_vehicle)
                self._tell_drops()
        except (OSError, ValueError) as exc:  # a closed socket or serial port: the link is gone
            if not self._stop.is_set():
                log.error("signing relay stopped: %s: %s", type(exc).__name__, exc)

    @staticmethod
    def _drain(conn: Any, handle: Callable[[Any], None]) -> None:
        while (m := conn.recv_msg()) is not None:  # all that arrived, parsed or buffered
            handle(m)

    def _to_vehicle(self, m: Any) -> None:
        kind = m.get_type()
        if kind == "BAD_DATA":
            self._n["corrupt"] += 1
            return
        if m.get_msgId() < 0:
            self._n["unsignable"] += 1  # its CRC extra is unknown: it cannot be packed again
            return
        mav = self._vehicle.mav
        mav.srcSystem, mav.srcComponent, mav.seq = (
            m.get_srcSystem(),
            m.get_srcComponent(),
            m.get_seq(),
        )
        mav.send(m)  # packed again with the signed flag, its CRC and the signature
        self._n["to"] += 1

    def _from_vehicle(self, m: Any) -> None:
        kind = m.get_type()
        if kind == "BAD_DATA":
            if "signature" not in str(getattr(m, "reason", "")):
                self._n["corrupt"] += 1
            return  # a rejected signature is counted by pymavlink
        if m.get_msgId() < 0:
            # pymavlink returns a message id it does not know before it checks the signature
            buf = bytearray(m.get_msgbuf())
            if not (len(buf) > 13 and buf[0] == 0xFD and buf[2] & 0x01):
                self._vehicle.mav.signing.reject_count += 1
                return
            src = (buf[5], buf[6])
            if not self._vehicle.mav.check_signature(buf, *src):
                self._vehicle.mav.signing.badsig_count += 1
                self._vehicle.mav.signing.reject_count += 1
                return
        self._gcs.write(bytes(m.get_msgbuf()))
        self._n["from"] += 1

    def _tell_drops(self) -> None:
        """A warning, at most every 10 s, while the vehicle's messages are being dropped."""
        now = time.monotonic()
        if now - self._told < 10.0:
            return
        c = self.counts()
        dropped = c.dropped_unsigned + c.dropped_bad_signature
        if dropped > self._dropped_told:
            self._told, self._dropped_told = now, dropped
            log.warning("%s (is signing on in the autopilot, with this key?)", c.line())
