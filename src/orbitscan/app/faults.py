"""``--fault KIND@WHEN``: the simulator's fault specs parsed and checked (vehicles/faults.py).

Accepted (one line per bad spec, naming what is accepted):

- ``blur-photo@N``, ``dark-photo@N``: photo number N (1-based);
- ``battery@PCT`` (at take-off) or ``battery@PCT:T`` (at vehicle time T s), PCT in 0..100;
- ``markers-hidden@T1-T2``: seconds of vehicle time, T1 < T2;
- ``gust@T``, ``kill@T``: seconds of vehicle time;
- ``compass-bias@DEG``: a constant compass bias from take-off, -180..180 deg;
- ``compass-drift@DEG``: a compass bias that runs on by DEG a minute from take-off, -60..60.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable

from orbitscan.vehicles.faults import FAULT_KINDS, MAX_DRIFT_DEG_MIN, Fault

__all__ = ["FAULT_HELP", "parse_fault", "parse_faults"]

FAULT_HELP = (
    "blur-photo@N, dark-photo@N (photo number), battery@PCT or battery@PCT:T, "
    "markers-hidden@T1-T2, gust@T, kill@T (T: seconds of vehicle time), compass-bias@DEG "
    "(-180 to 180), compass-drift@DEG (deg a minute, -60 to 60)"
)
_NUMBER = r"[0-9]+(?:\.[0-9]*)?"
_MAX_T_S = 86_400.0


def _seconds(text: str, spec: str) -> float:
    t = float(text)
    if not (math.isfinite(t) and 0 <= t <= _MAX_T_S):
        raise ValueError(f"--fault {spec}: time {text} s out of range; accepted: 0 to 86400 s")
    return t


def parse_fault(spec: str) -> Fault:
    """One ``KIND@WHEN`` spec as a :class:`Fault`; a bad one raises ValueError (one line).

    >>> parse_fault("blur-photo@10").photo
    10
    >>> f = parse_fault("battery@25:40")
    >>> f.battery_frac, f.t_s
    (0.25, 40.0)
    >>> parse_fault("markers-hidden@30-42.5").until_s
    42.5
    """
    text = spec.strip()
    shown = text[:60].encode("unicode_escape").decode("ascii")  # one line, whatever it holds
    kind, at, when = text.partition("@")
    kind = kind.strip().lower()
    if kind not in FAULT_KINDS:
        raise ValueError(
            f"--fault {shown}: unknown fault kind {kind[:30]!r}; accepted: {FAULT_HELP}"
        )
    when = when.strip()
    if not at or not when:
        raise ValueError(f"--fault {shown}: no @WHEN; accepted: {FAULT_HELP}")
    if kind in ("blur-photo", "dark-photo"):
        if not re.fullmatch(r"[0-9]{1,6}", when) or not 1 <= int(when) <= 100_000:
            raise ValueError(f"--fault {shown}: {kind} takes a photo number 1 to 100000 (@N)")
        return Fault(kind=kind, photo=int(when))  # type: ignore[arg-type]
    if kind == "battery":
        m = re.fullmatch(rf"({_NUMBER})%?(?::({_NUMBER}))?", when)
        if m is None or not 0 <= float(m.group(1)) <= 100:
            raise ValueError(
                f"--fault {shown}: battery takes a charge 0 to 100 % and an optional time "
                "(battery@PCT or battery@PCT:T)"
            )
        t_s = _seconds(m.group(2), shown) if m.group(2) is not None else 0.0
        return Fault(kind="battery", battery_frac=float(m.group(1)) / 100.0, t_s=t_s)
    if kind == "markers-hidden":
        m = re.fullmatch(rf"({_NUMBER})-({_NUMBER})", when)
        if m is None or not float(m.group(1)) < float(m.group(2)):
            raise ValueError(
                f"--fault {shown}: markers-hidden takes a window T1-T2 in seconds, T1 < T2"
            )
        return Fault(
            kind="markers-hidden",
            t_s=_seconds(m.group(1), shown),
            until_s=_seconds(m.group(2), shown),
        )
    if kind == "compass-bias":
        if not re.fullmatch(rf"[-+]?{_NUMBER}", when) or not abs(float(when)) <= 180:
            raise ValueError(f"--fault {shown}: compass-bias takes degrees -180 to 180 (@DEG)")
        return Fault(kind="compass-bias", bias_deg=float(when))
    if kind == "compass-drift":
        if not re.fullmatch(rf"[-+]?{_NUMBER}", when) or not abs(float(when)) <= MAX_DRIFT_DEG_MIN:
            raise ValueError(
                f"--fault {shown}: compass-drift takes degrees a minute -60 to 60 (@DEG)"
            )
        return Fault(kind="compass-drift", drift_deg_min=float(when))
    if not re.fullmatch(_NUMBER, when):
        raise ValueError(f"--fault {shown}: {kind} takes a time in seconds (@T)")
    return Fault(kind=kind, t_s=_seconds(when, shown))  # type: ignore[arg-type]


def parse_faults(specs: Iterable[str]) -> tuple[Fault, ...]:
    """All ``--fault`` specs, in order; the same photo spoilt twice is refused."""
    faults = tuple(parse_fault(s) for s in specs)
    photos = [f.photo for f in faults if f.photo is not None]
    dup = sorted({p for p in photos if photos.count(p) > 1})
    if dup:
        raise ValueError(
            f"--fault: photo {dup[0]} is given two photo faults; accepted: one per photo"
        )
    if sum(f.kind == "kill" for f in faults) > 1:
        raise ValueError("--fault: more than one kill; accepted: one kill@T")
    return faults
