"""The pre-flight checks of a real (MAVLink) vehicle as the page runs and shows them.

The checks are app/vehicle_checks.py's, on the drone the settings name: ``POST /api/checks``
connects, reads and judges the vehicle's readiness, and closes the link; the page shows each
check with its value and what it needs. Start is refused unless the newest checks of that URL
passed, every failure being forced by name (the settings' ``force``), and they are younger than
``max_age_s``; the flight then checks again on its own connection before anything arms.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Literal

from orbitscan.app.vehicle_checks import CheckResult, mark_forced

__all__ = ["PreflightChecks"]

CheckState = Literal["none", "running", "done", "failed"]


@dataclass(slots=True)
class PreflightChecks:
    """The newest pre-flight checks: of which vehicle, when, and their results."""

    max_age_s: float = 300.0  # older checks must be run again before a start
    state: CheckState = "none"
    url: str | None = None
    results: list[CheckResult] = field(default_factory=list)
    error: str | None = None  # the connection failed: why
    at: float | None = None  # time.monotonic() of the reading

    def begin(self, url: str) -> None:
        self.state, self.url, self.results, self.error, self.at = "running", url, [], None, None

    def finish(self, results: list[CheckResult]) -> None:
        self.state, self.results, self.at = "done", list(results), time.monotonic()

    def fail(self, error: str) -> None:
        self.state, self.error, self.at = "failed", error, time.monotonic()

    def refusal(self, url: str, force: tuple[str, ...]) -> str | None:
        """Why a flight with the vehicle at ``url`` may not start now, or None."""
        if self.state == "running":
            return "the pre-flight checks are still running"
        if self.url != url or self.state == "none":
            return f"run the pre-flight checks of {url} first"
        if self.state == "failed":
            return f"the pre-flight checks could not read the vehicle: {self.error}"
        if self.at is None or time.monotonic() - self.at > self.max_age_s:
            return f"the pre-flight checks are over {self.max_age_s:.0f} s old: run them again"
        failed = [r for r in mark_forced(self.results, force) if not r.ok and not r.forced]
        if failed:
            what = "; ".join(f"{r.name}: {r.value} (need {r.need})" for r in failed)
            names = ",".join(r.name for r in failed)
            return f"pre-flight checks failed: {what}; fix them, or force {names}"
        return None

    def view(self, url: str, force: tuple[str, ...]) -> dict[str, Any]:
        """What the page shows: each check (pass, fail or forced, with its line) and whether
        a start is allowed."""
        marked = mark_forced(self.results, force)
        return {
            "state": self.state,
            "url": self.url,
            "error": self.error,
            "age_s": round(time.monotonic() - self.at, 1) if self.at is not None else None,
            "checks": [{**r.as_dict(), "line": r.line} for r in marked],
            "force": list(force),
            "refusal": self.refusal(url, force),
        }
