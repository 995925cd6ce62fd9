"""Pre-flight checks of a real vehicle before arming: each a pass or a fail with the value read.

:func:`run_vehicle_checks` reads the vehicle's :class:`~orbitscan.vehicles.base.Readiness`
and judges it (:func:`judge_readiness`, pure); :func:`refuse_unless_forced` raises one line
naming every failed check that ``--force NAME`` did not accept. :func:`connect_checked` is the
opening of every flight on a MAVLink drone (``fly --connect``, ``track --connect``): connect,
check, report, refuse. The dashboard calls :func:`run_vehicle_checks` too and shows
:attr:`CheckResult.line`.

=================  =========================================================================
name               passes when
=================  =========================================================================
link               position telemetry younger than ``max_link_age_s`` (1 s); with more than
                   one autopilot on the link, the expected system id given
gps                a 3D fix (or DGPS/RTK) with at least ``min_satellites`` (6, PX4's
                   EKF2_REQ_NSATS default)
home               the autopilot has set its home position
battery            at least ``min_battery_frac`` (50 %) charge
failsafe-rc        RC loss does something: PX4 NAV_RCL_ACT hold/return/land (1-3); ArduPilot
                   FS_THR_ENABLE not 0
failsafe-link      data-link loss does something: PX4 NAV_DLL_ACT 1-3 (PX4's default 0 is
                   "disabled": orbitscan flies over the data link, so this fails by default);
                   ArduPilot FS_GCS_ENABLE not 0
failsafe-battery   low battery does something: PX4 COM_LOW_BAT_ACT 1-3 (0 only warns);
                   ArduPilot BATT_FS_LOW_ACT not 0
camera             a MAVLink camera component answers (or stills from the video stream)
gimbal             a gimbal answers
landed             not armed and not in the air (the flight starts on the ground)
=================  =========================================================================
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from orbitscan.vehicles.base import Readiness, VehicleError

if TYPE_CHECKING:
    from orbitscan.vehicles.mavlink import MavlinkParams, MavlinkVehicle

__all__ = [
    "CHECK_NAMES",
    "CheckResult",
    "VehicleCheckParams",
    "VehicleChecksFailed",
    "connect_checked",
    "judge_readiness",
    "mark_forced",
    "refuse_unless_forced",
    "run_vehicle_checks",
]

log = logging.getLogger(__name__)

CHECK_NAMES = (
    "link",
    "gps",
    "home",
    "battery",
    "failsafe-rc",
    "failsafe-link",
    "failsafe-battery",
    "camera",
    "gimbal",
    "landed",
)

_GOOD_FIX = ("FIX_3D", "FIX_DGPS", "RTK_FLOAT", "RTK_FIXED")
_PX4_ACTIONS = {0: "disabled", 1: "hold", 2: "return", 3: "land", 4: "?", 5: "terminate"}
_PX4_LOW_BAT = {0: "warning only", 1: "return", 2: "land", 3: "return, then land"}
_FAILSAFES = {  # check -> (PX4 name, ArduPilot name)
    "failsafe-rc": ("NAV_RCL_ACT", "FS_THR_ENABLE"),
    "failsafe-link": ("NAV_DLL_ACT", "FS_GCS_ENABLE"),
    "failsafe-battery": ("COM_LOW_BAT_ACT", "BATT_FS_LOW_ACT"),
}


@dataclass(frozen=True, kw_only=True, slots=True)
class VehicleCheckParams:
    """Thresholds of the pre-flight checks."""

    max_link_age_s: float = 1.0
    min_satellites: int = 6  # PX4 EKF2_REQ_NSATS default
    min_battery_frac: float = 0.5  # an orbit round on a half-full battery keeps the reserve

    def __post_init__(self) -> None:
        if not (self.max_link_age_s > 0 and math.isfinite(self.max_link_age_s)):
            raise ValueError(
                f"max_link_age_s must be a finite number > 0, got {self.max_link_age_s}"
            )
        if not 0 <= self.min_satellites <= 64:
            raise ValueError(f"min_satellites must be in 0..64, got {self.min_satellites}")
        if not 0 <= self.min_battery_frac <= 1:
            raise ValueError(f"min_battery_frac must be in [0, 1], got {self.min_battery_frac}")


@dataclass(frozen=True, kw_only=True, slots=True)
class CheckResult:
    """One check: passed or not, the value read and what it needs."""

    name: str
    ok: bool
    value: str
    need: str
    forced: bool = False  # failed, accepted by --force NAME

    @property
    def line(self) -> str:
        """``PASS gps: FIX_3D, 14 satellites`` / ``FAIL ... (need ...)`` / ``FORCED ...``."""
        word = "PASS" if self.ok else ("FORCED" if self.forced else "FAIL")
        need = "" if self.ok else f" (need {self.need})"
        return f"{word:6} {self.name}: {self.value}{need}"

    def as_dict(self) -> dict[str, Any]:
        return {
            "name": self.name, "ok": self.ok, "value": self.value, "need": self.need,
            "forced": self.forced,
        }  # fmt: skip


class VehicleChecksFailed(ValueError):
    """Pre-flight checks failed and were not forced: the vehicle is not armed."""

    def __init__(self, failed: list[CheckResult]) -> None:
        names = ",".join(r.name for r in failed)
        what = "; ".join(f"{r.name}: {r.value} (need {r.need})" for r in failed)
        super().__init__(
            f"pre-flight checks failed, not arming: {what}; fix them, or accept with "
            f"--force {names}"
        )
        self.failed = failed


def _failsafe(check: str, r: Readiness) -> CheckResult:
    px4_name, ap_name = _FAILSAFES[check]
    ardupilot = r.autopilot == "ardupilot"
    name = ap_name if ardupilot else px4_name
    value = r.failsafe_params.get(name)
    if value is None:
        return CheckResult(name=check, ok=False, value=f"{name} not readable", need=f"{name} set")
    v = int(value)
    if ardupilot:
        return CheckResult(
            name=check, ok=v != 0, value=f"{name}={v}" + (" (disabled)" if v == 0 else ""),
            need=f"{name} not 0",
        )  # fmt: skip
    table = _PX4_LOW_BAT if check == "failsafe-battery" else _PX4_ACTIONS
    return CheckResult(
        name=check,
        ok=v in (1, 2, 3),
        value=f"{name}={v} ({table.get(v, 'unknown')})",
        need=f"{name} 1, 2 or 3 ({'return or land' if table is _PX4_LOW_BAT else 'hold, return or land'})",
    )


def judge_readiness(
    r: Readiness, p: VehicleCheckParams = VehicleCheckParams()
) -> list[CheckResult]:
    """Every check of :data:`CHECK_NAMES` on one reading, in that order (pure)."""
    crowded = len(r.autopilots_heard) > 1 and not r.system_id_checked
    heard = f", autopilots heard {list(r.autopilots_heard)}" if crowded else ""
    out = [
        CheckResult(
            name="link",
            ok=r.link_age_s <= p.max_link_age_s and not crowded,
            value=f"telemetry {r.link_age_s:.1f} s old, {r.autopilot}, system id "
            f"{r.system_id}{heard}",
            need=f"telemetry younger than {p.max_link_age_s:g} s, and --system-id when more "
            "than one autopilot is heard",
        ),
        CheckResult(
            name="gps",
            ok=r.gps_fix in _GOOD_FIX and (r.satellites or 0) >= p.min_satellites,
            value=f"{r.gps_fix or 'no GPS report'}, {r.satellites if r.satellites is not None else '?'} satellites",
            need=f"a 3D fix and >= {p.min_satellites} satellites",
        ),
        CheckResult(
            name="home",
            ok=bool(r.home_set),
            value="home set"
            if r.home_set
            else ("home not set" if r.home_set is False else "no report"),
            need="the autopilot's home position",
        ),
        CheckResult(
            name="battery",
            ok=r.battery_frac is not None and r.battery_frac >= p.min_battery_frac,
            value=f"{r.battery_frac:.0%}" if r.battery_frac is not None else "no report",
            need=f">= {p.min_battery_frac:.0%}",
        ),
    ]
    out += [_failsafe(check, r) for check in ("failsafe-rc", "failsafe-link", "failsafe-battery")]
    out += [
        CheckResult(
            name="camera", ok=bool(r.camera),
            value="present" if r.camera else "no camera answers",
            need="a MAVLink camera, or --stills-from-video with --video",
        ),
        CheckResult(
            name="gimbal", ok=bool(r.gimbal), value="present" if r.gimbal else "no gimbal answers",
            need="a gimbal (MAVLink gimbal protocol)",
        ),
        CheckResult(
            name="landed", ok=not (r.armed or r.in_air),
            value=f"armed={r.armed}, in air={r.in_air}", need="on the ground, disarmed",
        ),
    ]  # fmt: skip
    return out


def check_force_names(force: Iterable[str]) -> tuple[str, ...]:
    """``--force`` values (comma-separated allowed) as check names; ValueError for others."""
    names = tuple(n.strip() for item in force for n in item.split(",") if n.strip())
    bad = [n for n in names if n not in CHECK_NAMES]
    if bad:
        raise ValueError(
            f"--force {','.join(bad)}: not a pre-flight check; accepted: {', '.join(CHECK_NAMES)}"
        )
    return names


def mark_forced(results: Iterable[CheckResult], force: Iterable[str]) -> list[CheckResult]:
    """The results with each failure that ``force`` (check names) names marked forced."""
    forced = set(force)
    return [
        r if r.ok or r.name not in forced
        else CheckResult(name=r.name, ok=False, value=r.value, need=r.need, forced=True)
        for r in results
    ]  # fmt: skip


def refuse_unless_forced(
    results: list[CheckResult], force: Iterable[str] = ()
) -> list[CheckResult]:
    """The results with forced failures marked; VehicleChecksFailed if any failure is left."""
    marked = mark_forced(results, check_force_names(force))
    failed = [r for r in marked if not r.ok and not r.forced]
    if failed:
        raise VehicleChecksFailed(failed)
    return marked


async def run_vehicle_checks(
    vehicle: Any, params: VehicleCheckParams = VehicleCheckParams()
) -> list[CheckResult]:
    """Read the vehicle's readiness and judge it; [] for a vehicle with nothing to check."""
    read = getattr(vehicle, "readiness", None)
    if read is None:
        return []
    return judge_readiness(await read(), params)


async def connect_checked(
    url: str,
    params: MavlinkParams,
    *,
    force: Iterable[str] = (),
    report: Callable[[CheckResult], None] | None = None,
) -> MavlinkVehicle:
    """Connect to the MAVLink vehicle at ``url`` and run the pre-flight checks before anything
    arms; the connected vehicle, which the caller closes.

    ``report`` gets every check as it is judged (pass, fail, or forced when ``force`` names the
    failure), each also logged. Raises ValueError in one line for a bad ``force`` name (before
    connecting), a failed connection, or failed checks (:class:`VehicleChecksFailed`; the link
    is closed then).
    """
    from orbitscan.vehicles.mavlink import MavlinkVehicle

    forced = check_force_names(force)
    try:
        veh = await MavlinkVehicle.connect(url, params)
    except VehicleError as exc:
        raise ValueError(f"--connect {url}: {exc}") from exc
    try:
        results = await run_vehicle_checks(veh)
        for r in mark_forced(results, forced):
            if report is not None:
                report(r)
            log.info("pre-flight %s", r.line)
        refuse_unless_forced(results, forced)
    except BaseException:
        await veh.close()
        raise
    return veh
