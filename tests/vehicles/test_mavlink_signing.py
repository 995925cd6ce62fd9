"""The signing relay on loopback between a pymavlink "vehicle" and a pymavlink "ground station"
(standing in for MAVSDK): what the ground station sends reaches the vehicle signed with its own
ids, what the vehicle signs reaches the ground station, and unsigned, forged and replayed
messages from the vehicle's side are dropped and counted; the key file's formats and refusals."""

from __future__ import annotations

import hashlib
import socket
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mav2

from orbitscan.vehicles.mavlink.signing import (
    SigningRelay,
    load_signing_key,
    pymavlink_device,
    setup_signing,
)

KEY = hashlib.sha256(b"orbitscan test key").digest()
OTHER_KEY = hashlib.sha256(b"someone else").digest()


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _conn(device: str, sysid: int, compid: int, key: bytes | None = None) -> Any:
    conn = mavutil.mavlink_connection(device, source_system=sysid, source_component=compid)
    conn.mav = mav2.MAVLink(conn, srcSystem=sysid, srcComponent=compid)
    conn.mav.robust_parsing = True
    conn.WIRE_PROTOCOL_VERSION, conn.first_byte = "2.0", False
    if key is not None:
        setup_signing(conn, key)
    return conn


def _until(conn: Any, cond: Any, timeout_s: float = 10.0) -> Any:
    """The first message for which ``cond`` holds (messages before it are returned too)."""
    seen: list[Any] = []
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        m = conn.recv_match(blocking=True, timeout=0.1)
        if m is None or m.get_type() == "BAD_DATA":
            continue
        seen.append(m)
        if cond(m):
            return m, seen
    raise AssertionError(f"not seen within {timeout_s} s; saw {[x.get_type() for x in seen]}")


def _text(m: Any, text: str) -> bool:
    return bool(m.get_type() == "STATUSTEXT" and m.text == text)


@pytest.fixture
def link() -> Iterator[tuple[SigningRelay, Any, Any]]:
    """(relay, vehicle, ground station): the vehicle sends to the relay's vehicle port (as the
    SITL and PX4 SITL do), the ground station to the relay's loopback port (as MAVSDK does)."""
    port = _free_udp_port()
    relay = SigningRelay(f"udpin://127.0.0.1:{port}", KEY).start()
    vehicle = _conn(f"udpout:127.0.0.1:{port}", 1, 1, KEY)
    gcs = _conn(f"udpout:127.0.0.1:{relay.port}", 245, 190)
    try:
        yield relay, vehicle, gcs
    finally:
        relay.stop()
        vehicle.close()
        gcs.close()
    assert not relay.running


def _introduce(vehicle: Any, gcs: Any) -> None:
    """Both ends send first (the relay answers the addresses it heard), until each hears one."""
    t_end = time.monotonic() + 10.0
    heard_v = heard_g = False
    while not (heard_v and heard_g) and time.monotonic() < t_end:
        vehicle.mav.heartbeat_send(2, 12, 0, 0, 3)
        gcs.mav.heartbeat_send(6, 8, 0, 0, 4)
        time.sleep(0.05)
        heard_g = heard_g or gcs.recv_match(type="HEARTBEAT", blocking=False) is not None
        heard_v = heard_v or vehicle.recv_match(type="HEARTBEAT", blocking=False) is not None
    assert heard_v and heard_g


def test_the_ground_stations_messages_reach_the_vehicle_signed_with_their_own_ids(
    link: tuple[SigningRelay, Any, Any],
) -> None:
    relay, vehicle, gcs = link
    _introduce(vehicle, gcs)
    seq = gcs.mav.seq
    gcs.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)  # arm
    m, _ = _until(vehicle, lambda m: m.get_type() == "COMMAND_LONG")
    # the vehicle rejects unsigned messages (setup_signing): arriving at all means signed
    assert m._signed and m._link_id == 0
    assert (m.get_srcSystem(), m.get_srcComponent(), m.get_seq()) == (245, 190, seq)
    assert (m.command, m.param1, m.target_system) == (400, 1.0, 1)
    assert m._header.incompat_flags & mav2.MAVLINK_IFLAG_SIGNED
    c = relay.counts()
    assert c.to_vehicle >= 2 and c.dropped_unsigned == 0 and c.dropped_bad_signature == 0


def test_unsigned_forged_and_replayed_messages_from_the_vehicle_are_dropped(
    link: tuple[SigningRelay, Any, Any],
) -> None:
    relay, vehicle, gcs = link
    _introduce(vehicle, gcs)
    sock = vehicle.port  # one socket, three senders on it: the vehicle, a spoofer, a replayer
    unsigned = mav2.MAVLink(vehicle, srcSystem=1, srcComponent=1)
    forger = mav2.MAVLink(vehicle, srcSystem=1, srcComponent=1)
    forger.signing.secret_key, forger.signing.sign_outgoing = OTHER_KEY, True
    forger.signing.link_id = vehicle.mav.signing.link_id
    forger.signing.timestamp = vehicle.mav.signing.timestamp + 10**9  # dated far ahead

    genuine = vehicle.mav.statustext_encode(6, b"genuine 1")
    frame = genuine.pack(vehicle.mav)  # signed, kept for the replay
    sock.sendto(frame, vehicle.destination_addr)
    _until(gcs, lambda m: _text(m, "genuine 1"))

    unsigned.statustext_send(2, b"unsigned")
    forger.statustext_send(2, b"forged")
    sock.sendto(frame, vehicle.destination_addr)  # the genuine frame again: a replay
    vehicle.mav.statustext_send(6, b"genuine 2")  # after a forged frame dated far ahead
    m, seen = _until(gcs, lambda m: _text(m, "genuine 2"))
    texts = [x.text for x in seen if x.get_type() == "STATUSTEXT"]
    assert texts == ["genuine 2"], texts
    assert m._header.incompat_flags & mav2.MAVLINK_IFLAG_SIGNED  # passed on as it came
    c = relay.counts()
    assert c.dropped_unsigned == 1, c
    assert c.dropped_bad_signature == 2, c  # the forged one and the replay
    assert c.from_vehicle >= 2


def test_a_vehicle_with_another_key_is_not_heard(link: tuple[SigningRelay, Any, Any]) -> None:
    relay, vehicle, gcs = link
    vehicle.mav.signing.secret_key = OTHER_KEY
    for _ in range(5):
        vehicle.mav.heartbeat_send(2, 12, 0, 0, 3)
        gcs.mav.heartbeat_send(6, 8, 0, 0, 4)
    t_end = time.monotonic() + 10.0
    while relay.counts().dropped_bad_signature < 5 and time.monotonic() < t_end:
        time.sleep(0.02)
    assert relay.counts().dropped_bad_signature == 5
    assert relay.counts().from_vehicle == 0
    assert gcs.recv_match(type="HEARTBEAT", blocking=False) is None


# --- the key file ------------------------------------------------------------------------------
def test_the_key_file_formats(tmp_path: Path) -> None:
    hexfile = tmp_path / "hex.key"
    hexfile.write_text(KEY.hex().upper() + "\n")
    assert load_signing_key(hexfile) == KEY
    phrase = tmp_path / "phrase.key"
    phrase.write_text("passphrase: orbitscan test key\n")
    assert load_signing_key(phrase) == KEY  # SHA-256 of the text, as MAVProxy derives it


@pytest.mark.parametrize(
    ("content", "said"),
    [
        (b"", "is empty"),
        (b"\n  \n", "is empty"),
        (KEY.hex()[:-1].encode(), "63 hex digits, not 64"),
        (KEY.hex().encode() + b"00", "66 hex digits, not 64"),
        (b"hunter2\n", "neither 64 hex digits nor a passphrase: line"),
        (b"passphrase:   \n", "empty passphrase"),
        (b"passphrase: one\ntwo\n", "more than one line"),
        (b"0" * 64, "all-zero key"),
        (KEY, "is not text"),
        (b"a" * 5000, "too large"),
    ],
)
def test_bad_key_files_are_refused_in_one_line(tmp_path: Path, content: bytes, said: str) -> None:
    path = tmp_path / "bad.key"
    path.write_bytes(content)
    with pytest.raises(ValueError) as err:
        load_signing_key(path)
    text = str(err.value)
    assert said in text and "; accepted: " in text and "\n" not in text
    assert "hunter2" not in text and KEY.hex() not in text  # the secret is never quoted


def test_missing_and_unreadable_key_files(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="cannot be read .*; accepted: "):
        load_signing_key(tmp_path / "nowhere.key")
    with pytest.raises(ValueError, match="cannot be read .*; accepted: "):
        load_signing_key(tmp_path)  # a folder


def test_vehicle_urls_for_pymavlink() -> None:
    assert pymavlink_device("udp://:14540") == ("udpin:0.0.0.0:14540", 115200)
    assert pymavlink_device("udpout://10.0.0.2:14550") == ("udpout:10.0.0.2:14550", 115200)
    assert pymavlink_device("tcpout://127.0.0.1:5760") == ("tcp:127.0.0.1:5760", 115200)
    assert pymavlink_device("tcpin://0.0.0.0:5760") == ("tcpin:0.0.0.0:5760", 115200)
    for bad in ("udpin://0.0.0.0", "serialflowcontrol:///dev/ttyUSB0:57600", "http://x:1"):
        with pytest.raises(ValueError, match="a signed link takes"):
            pymavlink_device(bad)
