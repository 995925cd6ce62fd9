"""Shared CLI plumbing: one console, JSON output, unit parsing, one-line errors."""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import sys
import tempfile
import tomllib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import typer
from rich.console import Console
from rich.progress import BarColumn, Progress, TaskID, TextColumn

from orbitscan.io.jsonable import to_jsonable

if TYPE_CHECKING:
    from orbitscan.vehicles.mavlink import MavlinkParams

__all__ = [
    "FORCE_OPTION",
    "GEOFENCE_OPTION",
    "MAX_SEED",
    "SIGNING_KEY_OPTION",
    "STILLS_FROM_VIDEO_OPTION",
    "SYSTEM_ID_OPTION",
    "CliError",
    "MavlinkFlags",
    "StatusFn",
    "check_connect_url",
    "check_count",
    "check_file_numbers",
    "check_image_size",
    "check_number",
    "check_work",
    "console",
    "err_console",
    "native_stderr_held",
    "parse_host",
    "parse_length_m",
    "parse_xy",
    "print_json",
    "read_signing_key",
    "status_bar",
]

MAX_SEED = 2**63 - 1  # every random generator of the simulator takes a seed up to this

console = Console()
err_console = Console(stderr=True)


class CliError(ValueError):
    """A user error the CLI reports as one line, exit code 2."""


def _quote(text: str, limit: int = 60) -> str:
    """``repr(text)``, shortened in the middle when long (a message stays readable)."""
    if len(text) <= limit:
        return repr(text)
    return repr(text[: limit // 2]) + "..." + repr(text[-limit // 4 :])


_LENGTH_UNITS = {"mm": 1e-3, "cm": 1e-2, "m": 1.0, "km": 1e3, "": 1.0}


def parse_length_m(text: str, *, what: str = "length", default_unit: str = "m") -> float:
    """Parse '2mm', '1.5cm', '0.02m' or a bare number (in ``default_unit``) into metres.

    >>> parse_length_m("2mm"), parse_length_m("1.5cm"), parse_length_m("3")
    (0.002, 0.015, 3.0)
    """
    m = re.fullmatch(r"\s*([-+]?\d*\.?\d+(?:[eE][-+]?\d+)?)\s*(mm|cm|m|km)?\s*(?:/px)?\s*", text)
    if not m:
        raise CliError(f"{what} {_quote(text)} is not a length; use e.g. 2mm, 1.5cm, 0.02m")
    unit = m.group(2) if m.group(2) is not None else default_unit
    value = float(m.group(1)) * _LENGTH_UNITS[unit]
    if not math.isfinite(value):
        raise CliError(f"{what} {_quote(text)} is not finite")
    return value


def parse_xy(text: str, *, what: str, n: int = 2) -> tuple[float, ...]:
    """Parse 'a,b' (or 'a,b,c' with n=3) into floats."""
    parts = [p.strip() for p in text.split(",")]
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != n or not all(math.isfinite(v) for v in values):
        example = ",".join(["1.5"] * n)
        raise CliError(f"{what} {_quote(text)} must be {n} comma-separated numbers, e.g. {example}")
    return values


def _fmt(x: float) -> str:
    return f"{x:g}"


def check_number(
    value: float | None,
    *,
    what: str,
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
    hi_open: bool = False,
    unit: str = "",
    hint: str = "",
) -> float | None:
    """Refuse a NaN, an infinity or a number outside [lo, hi] (open ends with ``*_open``).

    ``None`` (an option not given) passes through. The message names the option, the value and
    the accepted range, as every bad number on the command line does; ``hint`` follows it in
    parentheses (e.g. what 0 means).

    >>> check_number(2.0, what="--height", lo=0, lo_open=True, hi=500, unit="m")
    2.0
    >>> check_number(float("nan"), what="--height", lo=0, hi=500, unit="m")
    Traceback (most recent call last):
    ...
    orbitscan.cli.common.CliError: --height nan is not accepted; accepted: a number from 0 to 500 m
    """
    if value is None:
        return None
    v = float(value)
    below = lo is not None and (v <= lo if lo_open else v < lo)
    above = hi is not None and (v >= hi if hi_open else v > hi)
    if math.isfinite(v) and not below and not above:
        return v
    u = f" {unit}" if unit else ""
    if lo is not None and hi is not None:
        low = f"above {_fmt(lo)}" if lo_open else f"from {_fmt(lo)}"
        joint = (
            (" and below " if lo_open else ", below ")
            if hi_open
            else (", up to " if lo_open else " to ")
        )
        rng = f"a number {low}{joint}{_fmt(hi)}{u}"
    elif lo is not None:
        rng = f"a number {'above' if lo_open else 'of at least'} {_fmt(lo)}{u}"
    elif hi is not None:
        rng = f"a number {'below' if hi_open else 'of at most'} {_fmt(hi)}{u}"
    else:
        rng = "a finite number"
    tail = f" ({hint})" if hint else ""
    raise CliError(f"{what} {_fmt(v)} is not accepted; accepted: {rng}{tail}")


def check_count(value: int | None, *, what: str, lo: int, hi: int, hint: str = "") -> int | None:
    """Refuse a count outside [lo, hi]; ``None`` passes through.

    >>> check_count(100000, what="--levels", lo=1, hi=50)
    Traceback (most recent call last):
    ...
    orbitscan.cli.common.CliError: --levels 100000 is not accepted; accepted: a whole number from 1 to 50
    """
    if value is None:
        return None
    if not lo <= int(value) <= hi:
        tail = f" ({hint})" if hint else ""
        raise CliError(
            f"{what} {value} is not accepted; accepted: a whole number from {lo} to {hi}{tail}"
        )
    return int(value)


def parse_host(text: str, *, what: str = "--host", ipv6: bool = True) -> str:
    """An IP address (v4, or v6 unless ``ipv6`` is False) or ``localhost``; refused before any
    socket sees it (so a mistyped address is an error, not a DNS lookup or a silent send into
    nowhere).

    >>> parse_host("127.0.0.1"), parse_host(" ::1 "), parse_host("localhost")
    ('127.0.0.1', '::1', 'localhost')
    >>> parse_host("999.1.1.1")
    Traceback (most recent call last):
    ...
    orbitscan.cli.common.CliError: --host '999.1.1.1' is not accepted; accepted: an IP address (e.g. 127.0.0.1 or ::1) or localhost
    """
    import ipaddress

    host = text.strip()
    if host.lower() == "localhost":
        return "localhost"
    try:
        address = ipaddress.ip_address(host)
    except ValueError:
        address = None
    if address is None or (address.version == 6 and not ipv6):
        kind = (
            "an IP address (e.g. 127.0.0.1 or ::1)" if ipv6 else "an IPv4 address (e.g. 127.0.0.1)"
        )
        raise CliError(f"{what} {_quote(text)} is not accepted; accepted: {kind} or localhost")
    return str(address)


def check_work(estimate: float, *, what: str, limit: float, unit: str, hint: str = "") -> None:
    """Refuse a job whose estimated size (photos, grid cells, points) exceeds ``limit``.

    Called before anything is allocated, so a huge request is refused at once with the estimate
    instead of exhausting the memory or running for hours.

    >>> check_work(2.6e9, what="the orbit", limit=1e5, unit="photos", hint="raise --angle-step-deg")
    Traceback (most recent call last):
    ...
    orbitscan.cli.common.CliError: the orbit would need about 2.6e+09 photos, more than the limit of 100000; raise --angle-step-deg
    """
    if not math.isfinite(estimate) or estimate > limit:
        est = "an unbounded number of" if not math.isfinite(estimate) else f"about {estimate:.3g}"
        tail = f"; {hint}" if hint else ""
        raise CliError(f"{what} would need {est} {unit}, more than the limit of {limit:g}{tail}")


# The connection URLs MAVSDK opens (its ConnectionResult for anything else comes only after a
# timeout): network ones end in :PORT, serial ones name a device.
_CONNECT_URL = re.compile(
    r"(?:(?P<net>udp|udpin|udpout|tcp|tcpin|tcpout)://[^/\s]*:(?P<port>\d{1,5})"
    r"|(?:serial|serialflowcontrol)://[^\s]+)"
)


def check_connect_url(url: str) -> None:
    """Refuse a ``--connect`` value MAVSDK would not open, before anything connects.

    >>> check_connect_url("udpin://0.0.0.0:14540")
    >>> check_connect_url("udpin://0.0.0.0")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    orbitscan.cli.common.CliError: --connect udpin://0.0.0.0 is not a MAVLink connection URL; ...
    """
    m = _CONNECT_URL.fullmatch(url.strip())
    if m is None or (m.group("port") is not None and not 1 <= int(m.group("port")) <= 65535):
        raise CliError(
            f"--connect {url[:80]} is not a MAVLink connection URL; accepted: "
            "udpin://HOST:PORT (e.g. udpin://0.0.0.0:14540), udpout://, udp://, tcpin://, "
            "tcpout://, tcp:// with a port from 1 to 65535, or serial:///dev/ttyUSB0:57600"
        )


# The MAVLink options `fly --connect` and `track --connect` share, defined once (a typer
# OptionInfo is only read when the command is built, so two verbs may use the same one).
# --connect and the video URL keep their own help in each verb: they say what the verb does.
STILLS_FROM_VIDEO_OPTION: Any = typer.Option(
    False, "--stills-from-video", help="MAVLink: photos are the newest video frame."
)
FORCE_OPTION: Any = typer.Option(
    None, "--force", help="MAVLink: fly despite this failed pre-flight check (repeatable)."
)
SYSTEM_ID_OPTION: Any = typer.Option(
    None, "--system-id", help="MAVLink: only the autopilot of this system id (1-255)."
)
SIGNING_KEY_OPTION: Any = typer.Option(
    None,
    "--signing-key",
    help="MAVLink 2 signing: sign what is sent and accept only signed messages, with the key in "
    "this file (64 hex digits, or a line passphrase:TEXT, the key being SHA-256 of TEXT).",
)
GEOFENCE_OPTION: Any = typer.Option(
    None,
    "--geofence",
    help="MAVLink limits: max-distance=M,max-height=M (120),min-height=M (1),max-speed=M/S "
    "(5),max-yaw-rate=DEG/S (60).",
)


@dataclass(frozen=True, kw_only=True, slots=True)
class MavlinkFlags:
    """The MAVLink flags of a flying verb (``fly``, ``track``), checked together on
    construction, before anything connects or any run folder is made; one line each.

    Without ``connect`` none of the others may be given. ``video_flag`` is the verb's name for
    the video URL option (``fly --video``; ``track --video`` is the stream size, so its URL is
    ``--video-url``), used in the messages.

    >>> MavlinkFlags(connect=None, force=("gps",))  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    orbitscan.cli.common.CliError: --video-url, --stills-from-video, ... need --connect URL
    """

    connect: str | None
    video_url: str | None = None
    stills_from_video: bool = False
    force: tuple[str, ...] = ()
    system_id: int | None = None
    geofence: str | None = None
    video_flag: str = "--video-url"
    signing_key: str | None = None  # the key file
    key: bytes | None = field(default=None, init=False, repr=False)  # read from it

    def __post_init__(self) -> None:
        if self.connect is None:
            given = (self.video_url, self.system_id, self.geofence, self.signing_key)
            if self.stills_from_video or self.force or any(v is not None for v in given):
                raise CliError(
                    f"{self.video_flag}, --stills-from-video, --force, --system-id, --geofence "
                    "and --signing-key need --connect URL"
                )
            return
        from orbitscan.app.mavlink_flight import parse_geofence
        from orbitscan.app.vehicle_checks import check_force_names

        check_connect_url(self.connect)
        if self.system_id is not None:
            check_number(self.system_id, what="--system-id", lo=1, hi=255)
        check_force_names(self.force)
        parse_geofence(self.geofence)
        if self.signing_key is not None:
            object.__setattr__(self, "key", read_signing_key(self.signing_key))

    def params(self, camera: str) -> MavlinkParams:
        """The link's parameters for a drone carrying ``camera`` (a camera database name)."""
        from orbitscan.app.mavlink_flight import parse_geofence
        from orbitscan.vehicles.mavlink import MavlinkParams

        return MavlinkParams(
            video_url=self.video_url,
            stills_from_video=self.stills_from_video,
            camera=camera,
            system_id=self.system_id,
            geofence=parse_geofence(self.geofence),
            signing_key=self.key,
        )


def read_signing_key(path: str) -> bytes:
    """The MAVLink signing key in the file ``path``, refused in one line (before anything
    connects) when the file is missing, unreadable or malformed."""
    from orbitscan.vehicles.mavlink.signing import load_signing_key

    try:
        return load_signing_key(path)
    except ValueError as exc:
        raise CliError(f"--signing-key {exc}") from None


def _first_non_finite(data: Any, where: str = "") -> tuple[str, float] | None:
    """The first NaN or infinity in parsed TOML/JSON data, with its dotted key."""
    if isinstance(data, float):
        return None if math.isfinite(data) else (where or "value", data)
    if isinstance(data, dict):
        items = ((f"{where}.{k}" if where else str(k), v) for k, v in data.items())
    elif isinstance(data, list):
        items = ((f"{where}[{i}]", v) for i, v in enumerate(data))
    else:
        return None
    for key, value in items:
        hit = _first_non_finite(value, key)
        if hit is not None:
            return hit
    return None


def check_file_numbers(path: str | Path | None, *, what: str) -> None:
    """Refuse a TOML or JSON file holding a NaN or an infinity anywhere (TOML's ``nan``/``inf``,
    JSON's ``NaN``/``Infinity``, ``1e400``): wherever a file gives a number it must be finite.

    Called before the file's own loader, so nothing is computed from the NaN first. A name that
    is no file (a shipped scene), a missing, unreadable or malformed file pass: the loader
    reports those in its own words.

    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "s.toml"
    >>> _ = p.write_text("[sun]\\nazimuth_deg = nan\\n")
    >>> check_file_numbers(p, what="scene file")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    orbitscan.cli.common.CliError: scene file .../s.toml: sun.azimuth_deg = nan is not accepted; accepted: a finite number
    """
    if path is None:
        return
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in (".toml", ".json", ".geojson") or not p.is_file():
        return
    try:
        text = p.read_text(encoding="utf-8")
        data = tomllib.loads(text) if suffix == ".toml" else json.loads(text)
    except (OSError, ValueError):  # UnicodeDecodeError, TOML and JSON errors are ValueErrors
        return
    hit = _first_non_finite(data)
    if hit is not None:
        key, value = hit
        raise CliError(f"{what} {p}: {key} = {value} is not accepted; accepted: a finite number")


@contextlib.contextmanager
def native_stderr_held() -> Iterator[list[str]]:
    """Hold what C libraries write straight to file descriptor 2 during the block (libpng's
    "libpng error: ...", libjpeg's "Premature end of JPEG file"), so that a bad file still
    gives one error line; the yielded list receives the text when the block ends.

    Where descriptor 2 cannot be redirected, the block runs as is and the list stays empty.
    """
    held: list[str] = []
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError, AttributeError):
        yield held
        return
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield held
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            held.append(tmp.read().decode("utf-8", "replace").strip())


# Detection takes about 6 bytes a pixel: 120 MP (every drone camera, the largest aerial ones
# are 100 MP) stays well inside 1 GB. A small PNG of zeros can claim far more.
MAX_IMAGE_PIXELS = 120_000_000


def check_image_size(path: Path) -> None:
    """Refuse an image whose header claims more than MAX_IMAGE_PIXELS, before decoding it."""
    import warnings

    from PIL import Image

    limit, Image.MAX_IMAGE_PIXELS = Image.MAX_IMAGE_PIXELS, None  # the size is judged here
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # PIL's complaints about odd headers: OpenCV decides
            with Image.open(path) as im:  # reads the header only
                width, height = im.size
    except Exception:  # any header PIL cannot read (crafted ones raise odd types): OpenCV decides
        return
    finally:
        Image.MAX_IMAGE_PIXELS = limit
    if width * height > MAX_IMAGE_PIXELS:
        raise ValueError(
            f"image {str(path)!r} is {width} x {height} px ({width * height / 1e6:.0f} million "
            f"pixels); accepted: at most {MAX_IMAGE_PIXELS // 1_000_000} million (scale it down)"
        )


class StatusFn(Protocol):
    """Updates a :func:`status_bar`: its status text, and how far along of how much."""

    def __call__(
        self, status: str, *, completed: float | None = None, total: float | None = None
    ) -> None: ...


@contextlib.contextmanager
def status_bar(label: str, *, transient: bool) -> Iterator[StatusFn]:
    """A progress bar on stderr (``label``, the bar, a status text) for a flight's verb; yields
    ``show(status, completed=, total=)``, which the verb calls from the runner's progress
    callback (``total`` counts on its first call only; None: a bar without an end).

    The bar appears with the first update: a flight refused on the ground (a bad scene, camera
    or run folder) prints its one error line and no bar.
    """
    with Progress(
        TextColumn(f"[bold]{label}[/]"),
        BarColumn(),
        TextColumn("{task.fields[status]}"),
        console=err_console,
        transient=transient,
    ) as bar:
        tasks: list[TaskID] = []

        def show(
            status: str, *, completed: float | None = None, total: float | None = None
        ) -> None:
            if not tasks:
                tasks.append(bar.add_task(label, total=total, status=status))
            bar.update(tasks[0], completed=completed, status=status)

        yield show


def print_json(obj: Any) -> None:
    """Print one JSON object on stdout (no rich markup)."""
    print(json.dumps(to_jsonable(obj), indent=2, sort_keys=False))
