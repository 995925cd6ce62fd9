"""The fuzz suite's harness: run `orbitscan` in-process under a time and a memory budget, and
judge what came out against the CLI's promise.

The promise, for every verb and any input: exit 0 with a valid result (with ``--json``, JSON
values and no NaN or infinity), or exit 2 with exactly one stderr line
``orbitscan: error: ...`` that is not an out-of-memory report; within 10 s and 1 GiB; never a
traceback. A breach names the command line that caused it.

The time budget is a SIGALRM timer raising :class:`FuzzTimeout` (a BaseException, so the CLI's
error edge cannot swallow it) in the main thread; a hang inside one long C call is only
noticed when the call returns (pytest-timeout is the last resort).

The memory budget is the growth of the peak resident size during the call (VmHWM, reset
through /proc/self/clear_refs before it), at most 1 GiB. RLIMIT_AS alone at the virtual size
plus 1 GiB does not work here: Mesa's llvmpipe maps about 1 GB of address space for its first
OpenGL context, and its LLVM aborts the whole process ("LLVM ERROR: Unable to allocate section
memory") when it cannot, as numba's LLVM would. So RLIMIT_AS is set to the virtual size plus
4 GiB as a backstop only: a runaway allocation fails at once (numpy raises MemoryError, which
the CLI reports as "out of memory", a breach here) instead of filling the shared machine.
"""

from __future__ import annotations

import contextlib
import ctypes
import io
import json
import logging
import os
import re
import resource
import shlex
import signal
import sys
import tempfile
import time
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

from orbitscan.cli import main

__all__ = [
    "MEMORY_BUDGET_B",
    "TIME_BUDGET_S",
    "FuzzTimeout",
    "Outcome",
    "check_outcome",
    "fuzz_profile_name",
    "judge",
    "run_cli",
]

TIME_BUDGET_S = 10.0
MEMORY_BUDGET_B = 1 << 30  # peak resident growth
ADDRESS_SPACE_BACKSTOP_B = 4 << 30  # virtual growth (RLIMIT_AS)

# Set to a file name to record every breach there (one JSON line each) instead of failing at
# the first: how the list of failures for a verb is collected.
REPORT_ENV = "ORBITSCAN_FUZZ_REPORT"
# Set to a file name to record every outcome (exit code, first stderr line): what the examples
# reach, to tell a fuzz that explores from one that only trips the first check.
STATS_ENV = "ORBITSCAN_FUZZ_STATS"

PROFILE_ENV = "ORBITSCAN_FUZZ"  # "long": the profile `make fuzz` runs


def fuzz_profile_name() -> str:
    """The hypothesis profile (registered in conftest.py) the fuzz suite runs under."""
    return "orbitscan-fuzz-long" if os.environ.get(PROFILE_ENV) == "long" else "orbitscan-fuzz"


_QUIET_WARNINGS = (DeprecationWarning, PendingDeprecationWarning, ImportWarning, ResourceWarning)


class FuzzTimeout(BaseException):
    """The time budget ran out (BaseException: `main` must not report it as a user error)."""


@dataclass(frozen=True, kw_only=True)
class Outcome:
    """What one in-process run of the CLI gave."""

    argv: tuple[str, ...]
    rc: int | None  # None: the call did not return (timeout or an escaped exception)
    out: str
    err: str
    wall_s: float
    peak_growth_b: int = 0  # growth of the peak resident size during the call
    time_budget_s: float = TIME_BUDGET_S
    escaped: str | None = None  # the exception that got out of main(), if any

    @property
    def command(self) -> str:
        return shlex.join(["orbitscan", *self.argv])


def _status_b(field: str) -> int:
    """A memory field of /proc/self/status (VmSize, VmRSS, VmHWM) in bytes."""
    with open("/proc/self/status", encoding="ascii") as f:
        for line in f:
            if line.startswith(f"{field}:"):
                return int(line.split()[1]) * 1024
    raise RuntimeError(f"no {field} in /proc/self/status")


def _reset_peak_rss() -> None:
    with open("/proc/self/clear_refs", "w", encoding="ascii") as f:
        f.write("5")


@contextlib.contextmanager
def memory_budget(extra_b: int) -> Iterator[None]:
    """Let the process map at most ``extra_b`` more bytes for the duration of the block."""
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    limit = _status_b("VmSize") + extra_b
    if hard != resource.RLIM_INFINITY:
        limit = min(limit, hard)
    resource.setrlimit(resource.RLIMIT_AS, (limit, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


@contextlib.contextmanager
def time_budget(seconds: float) -> Iterator[None]:
    """Raise :class:`FuzzTimeout` in the main thread after ``seconds``; restores any timer
    that was running (pytest-timeout's) with the time it had left."""

    def _alarm(signum: int, frame: object) -> None:
        raise FuzzTimeout(f"over the {seconds:g} s budget")

    old_handler = signal.signal(signal.SIGALRM, _alarm)
    prev_delay, prev_interval = signal.setitimer(signal.ITIMER_REAL, seconds)
    t0 = time.monotonic()
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old_handler)
        if prev_delay > 0:
            left = max(prev_delay - (time.monotonic() - t0), 1e-3)
            signal.setitimer(signal.ITIMER_REAL, left, prev_interval)


_libc = ctypes.CDLL(None)

# main() calls logging.basicConfig, which would bind a handler to the stderr of the first call
# (a capture buffer here); a handler in place makes it a no-op, and run_cli adds its own.
if not logging.getLogger().handlers:
    logging.getLogger().addHandler(logging.NullHandler())


@contextlib.contextmanager
def captured_fds() -> Iterator[list[str]]:
    """Capture what C code writes to file descriptors 1 and 2 (COLMAP's and OpenGL's logs);
    the yielded list receives the two texts when the block ends."""
    texts: list[str] = []
    sys.stdout.flush()
    sys.stderr.flush()
    with tempfile.TemporaryFile() as out_file, tempfile.TemporaryFile() as err_file:
        files = (out_file, err_file)
        saved = [os.dup(1), os.dup(2)]
        try:
            for fd, f in zip((1, 2), files, strict=True):
                os.dup2(f.fileno(), fd)
            yield texts
        finally:
            _libc.fflush(None)
            for fd, s in zip((1, 2), saved, strict=True):
                os.dup2(s, fd)
                os.close(s)
            for f in files:
                f.seek(0)
                texts.append(f.read().decode("utf-8", "replace"))


def run_cli(
    argv: Sequence[str],
    *,
    time_s: float = TIME_BUDGET_S,
) -> Outcome:
    """Run ``orbitscan ARGV`` in this process with stdout and stderr captured (Python's and the
    file descriptors'), log records and warnings as a fresh process would print them, under the
    time and memory budgets."""
    argv = tuple(argv)
    out, err = io.StringIO(), io.StringIO()
    handler = logging.StreamHandler(err)
    handler.setLevel(logging.WARNING)
    handler.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
    root = logging.getLogger()
    rc: int | None = None
    escaped: str | None = None
    _reset_peak_rss()
    rss0 = _status_b("VmRSS")
    t0 = time.monotonic()
    root.addHandler(handler)
    try:
        with (
            captured_fds() as fd_texts,
            contextlib.redirect_stdout(out),
            contextlib.redirect_stderr(err),
            warnings.catch_warnings(record=True) as caught,
        ):
            warnings.simplefilter("always")
            try:
                with memory_budget(ADDRESS_SPACE_BACKSTOP_B), time_budget(time_s):
                    rc = main(list(argv))
            except FuzzTimeout as exc:
                escaped = f"timeout: {exc}"
            except BaseException as exc:  # anything main() let out is a breach
                escaped = f"{type(exc).__name__} escaped main(): {exc}"
    finally:
        root.removeHandler(handler)
    wall_s = time.monotonic() - t0
    peak_growth_b = _status_b("VmHWM") - rss0
    shown = [w for w in caught if not issubclass(w.category, _QUIET_WARNINGS)]
    warn_text = "".join(
        warnings.formatwarning(w.message, w.category, w.filename, w.lineno) for w in shown
    )
    return Outcome(
        argv=argv,
        rc=rc,
        out=out.getvalue() + fd_texts[0],
        err=err.getvalue() + fd_texts[1] + warn_text,
        wall_s=wall_s,
        peak_growth_b=peak_growth_b,
        time_budget_s=time_s,
        escaped=escaped,
    )


def _reject_constant(name: str) -> float:
    raise ValueError(f"{name} in the JSON output")


def _json_values(text: str) -> list[object]:
    """The JSON values printed one after another (a JSON document, JSON Lines, or pretty-printed
    objects in a row); ValueError on anything else, NaN and infinities included."""
    decoder = json.JSONDecoder(parse_constant=_reject_constant)
    values: list[object] = []
    i = 0
    while True:
        while i < len(text) and text[i].isspace():
            i += 1
        if i == len(text):
            break
        value, i = decoder.raw_decode(text, i)
        values.append(value)
    if not values:
        raise ValueError("no JSON on stdout")
    return values


_NAN_WORD = re.compile(r"(?<![\w.])[-+]?(nan|inf)(?![\w])", re.IGNORECASE)


def judge(
    outcome: Outcome,
    *,
    exit_1_ok: bool = False,
    error_lines: int | None = 1,
    non_finite: Sequence[str] = (),
) -> str | None:
    """What is wrong with ``outcome`` (None: nothing).

    ``exit_1_ok``: the verb documents exit code 1 for a negative result (no route, an incomplete
    reconstruction); it must still print no internal error. ``error_lines``: the number of
    error lines an exit 2 must print (None: one or more, for verbs that report each bad input
    file on its own line). ``non_finite``: the options given a NaN or an infinity where a
    number belongs; exit 0 then is a silent wrong answer.
    """
    o = outcome
    if o.escaped is not None:
        return o.escaped
    if "Traceback (most recent call last)" in o.err or "Traceback (most recent" in o.out:
        return "a traceback was printed"
    if o.wall_s > o.time_budget_s:
        return f"took {o.wall_s:.1f} s, over the {o.time_budget_s:g} s budget"
    if o.peak_growth_b > MEMORY_BUDGET_B:
        return f"used {o.peak_growth_b / 2**20:.0f} MiB more memory, over the 1 GiB budget"
    # A terminal breaks lines at \n (and \r returns the cursor); str.splitlines would also
    # break at \x1c, \x85 and friends, which a fuzzed value may hold.
    lines = [line for line in re.split(r"\r\n|\r|\n", o.err) if line.strip()]
    if o.rc == 0:
        if non_finite:
            return f"exit 0 although {', '.join(non_finite)} is not a finite number"
        if "--json" in o.argv:
            try:
                _json_values(o.out)
            except ValueError as exc:
                return f"exit 0 but stdout is not valid JSON: {exc}"
        elif m := _NAN_WORD.search(o.out):
            return f"exit 0 but the output says {m.group(0)!r}"
        return None
    if o.rc == 2:
        bad = [line for line in lines if not line.startswith("orbitscan: error: ")]
        if not lines:
            return "exit 2 with nothing on stderr"
        if bad:
            return f"exit 2 with a stderr line that is not an error line: {bad[0]!r}"
        if error_lines is not None and len(lines) != error_lines:
            return f"exit 2 with {len(lines)} error lines, expected {error_lines}"
        if any("out of memory" in line for line in lines):
            return "over the memory budget (out of memory)"
        return None
    if o.rc == 1 and exit_1_ok and not any("internal error" in line for line in lines):
        return None
    if o.rc == 1:
        return "exit 1 (internal error)"
    return f"exit code {o.rc}"


def check_outcome(outcome: Outcome, **judge_kw: object) -> None:
    """Fail (AssertionError naming the command) when :func:`judge` finds something wrong; with
    $ORBITSCAN_FUZZ_REPORT set, record it there instead and go on."""
    problem = judge(outcome, **judge_kw)  # type: ignore[arg-type]
    stats = os.environ.get(STATS_ENV)
    if stats:
        first = next((line for line in outcome.err.splitlines() if line.strip()), "")
        with open(stats, "a", encoding="utf-8") as f:
            row = {
                "argv": outcome.argv[:2],
                "rc": outcome.rc,
                "err": first[:160],
                "s": outcome.wall_s,
            }
            f.write(json.dumps({**row, "problem": problem}) + "\n")
    if problem is None:
        return
    report = os.environ.get(REPORT_ENV)
    if report:
        with open(report, "a", encoding="utf-8") as f:
            row = {
                "problem": problem,
                "command": outcome.command,
                "rc": outcome.rc,
                "stderr": outcome.err[-2000:],
                "stdout": outcome.out[-500:],
                "wall_s": round(outcome.wall_s, 2),
            }
            f.write(json.dumps(row) + "\n")
        return
    raise AssertionError(
        f"{problem}\n  command: {outcome.command}\n  exit code: {outcome.rc}, "
        f"{outcome.wall_s:.2f} s\n  stderr: {outcome.err[-2000:]!r}\n  stdout: {outcome.out[-800:]!r}"
    )
