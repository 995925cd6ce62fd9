"""The fuzz harness catches what it is there to catch: a hang, a memory blow-up, a traceback, an
internal error, a second error line, a NaN in JSON, C code writing to stderr."""

from __future__ import annotations

import os
import time
import warnings

import numpy as np
import pytest
from fuzz_helpers import Outcome, check_outcome, judge, run_cli

import orbitscan.cli.cameras as cameras_cli


def _verb_does(monkeypatch: pytest.MonkeyPatch, action) -> None:  # type: ignore[no-untyped-def]
    """Make `orbitscan cameras` run ``action`` inside the verb."""

    def load(*_args: object, **_kwargs: object) -> dict[str, object]:
        action()
        return {}

    monkeypatch.setattr(cameras_cli, "load_camera_database", load)


def test_a_clean_run_and_a_clean_error_pass() -> None:
    ok = run_cli(["cameras", "--json"])
    assert ok.rc == 0 and judge(ok) is None and ok.out.lstrip().startswith("[")
    bad = run_cli(["plan", "height", "--camera", "nosuchcamera", "--gsd", "2cm"])
    assert bad.rc == 2 and judge(bad) is None


def test_a_hang_is_cut_at_the_time_budget(monkeypatch: pytest.MonkeyPatch) -> None:
    _verb_does(monkeypatch, lambda: time.sleep(30))
    o = run_cli(["cameras"], time_s=0.3)
    assert o.rc is None and o.wall_s < 5
    assert judge(o) is not None and "timeout" in judge(o)  # type: ignore[operator]


def test_pytest_timeouts_timer_survives_the_budget(monkeypatch: pytest.MonkeyPatch) -> None:
    import signal

    previous = signal.signal(signal.SIGALRM, lambda *_: None)
    signal.setitimer(signal.ITIMER_REAL, 100.0)
    try:
        run_cli(["cameras"], time_s=5)
        left, _ = signal.getitimer(signal.ITIMER_REAL)
        assert 90 < left <= 100
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def test_a_memory_blow_up_is_a_breach(monkeypatch: pytest.MonkeyPatch) -> None:
    _verb_does(monkeypatch, lambda: np.ones((1 << 30) // 8 + (64 << 20) // 8).sum())
    # Writing 1 GiB took 11 s on a loaded CI machine: the time budget is not what is tested here.
    o = run_cli(["cameras"], time_s=120)
    assert o.peak_growth_b > 1 << 30
    assert "over the 1 GiB budget" in (judge(o) or "")


def test_a_runaway_allocation_fails_at_the_backstop(monkeypatch: pytest.MonkeyPatch) -> None:
    _verb_does(monkeypatch, lambda: np.empty((6 << 30) // 8))  # more than the 4 GiB backstop
    o = run_cli(["cameras"], time_s=120)
    assert o.rc == 2 and "out of memory" in o.err
    assert judge(o) == "over the memory budget (out of memory)"


def test_an_internal_error_fails(monkeypatch: pytest.MonkeyPatch, tmp_path) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    _verb_does(monkeypatch, lambda: {}["missing"])
    o = run_cli(["cameras"])
    assert o.rc == 1 and judge(o) == "exit 1 (internal error)"
    assert judge(o, exit_1_ok=True) == "exit 1 (internal error)"


def test_a_printed_traceback_fails() -> None:
    o = Outcome(argv=("x",), rc=2, out="", err="Traceback (most recent call last):\n", wall_s=0)
    assert judge(o) == "a traceback was printed"


def test_c_level_stderr_counts_as_a_line(monkeypatch: pytest.MonkeyPatch) -> None:
    def native_noise_then_error() -> None:
        os.write(2, b"libfoo: something broke\n")
        raise ValueError("bad input; accepted: good input")

    _verb_does(monkeypatch, native_noise_then_error)
    o = run_cli(["cameras"])
    assert "libfoo: something broke" in o.err
    assert "not an error line" in (judge(o) or "")


def test_a_warning_counts_as_a_line(monkeypatch: pytest.MonkeyPatch) -> None:
    def warn_then_error() -> None:
        warnings.warn("divide by zero", RuntimeWarning, stacklevel=1)
        raise ValueError("bad input; accepted: good input")

    _verb_does(monkeypatch, warn_then_error)
    o = run_cli(["cameras"])
    assert "RuntimeWarning: divide by zero" in o.err and judge(o) is not None


@pytest.mark.parametrize(
    ("out", "verdict"),
    [
        ('{"a": 1}', None),
        ('{"a": 1}\n{"b": 2}\n', None),
        ('{\n  "a": 1\n}\n{\n  "b": [1, 2]\n}\n', None),
        ('{"a": NaN}', "exit 0 but stdout is not valid JSON: NaN in the JSON output"),
        ('{"a": Infinity}', "exit 0 but stdout is not valid JSON: Infinity in the JSON output"),
        ("", "exit 0 but stdout is not valid JSON: no JSON on stdout"),
        ("table", "exit 0 but stdout is not valid JSON: Expecting value: line 1 column 1 (char 0)"),
    ],
)
def test_json_output_is_checked(out: str, verdict: str | None) -> None:
    o = Outcome(argv=("cameras", "--json"), rc=0, out=out, err="", wall_s=0)
    assert judge(o) == verdict


def test_text_output_with_nan_and_accepted_nan_fail() -> None:
    o = Outcome(argv=("plan", "height"), rc=0, out="best height  nan m\n", wall_s=0, err="")
    assert judge(o) == "exit 0 but the output says 'nan'"
    fine = Outcome(
        argv=("plan", "height"), rc=0, out="best height 5.0 m (finance)\n", wall_s=0, err=""
    )
    assert judge(fine) is None
    assert judge(fine, non_finite=("--clearance nan",)) == (
        "exit 0 although --clearance nan is not a finite number"
    )


def test_error_line_count_and_shape() -> None:
    def o(err: str, rc: int = 2) -> Outcome:
        return Outcome(argv=("x",), rc=rc, out="", err=err, wall_s=0)

    assert judge(o("orbitscan: error: a; b\n")) is None
    assert judge(o("orbitscan: error: a\norbitscan: error: b\n")) == (
        "exit 2 with 2 error lines, expected 1"
    )
    assert judge(o("orbitscan: error: a\norbitscan: error: b\n"), error_lines=None) is None
    assert judge(o("")) == "exit 2 with nothing on stderr"
    assert judge(o("orbitscan: error: x \x1c y\n")) is None  # not a line break on a terminal
    assert judge(o("", rc=3)) == "exit code 3"


def test_check_outcome_names_the_command(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("ORBITSCAN_FUZZ_REPORT", raising=False)
    o = Outcome(argv=("plan", "orbit", "--levels", "1e9"), rc=1, out="", err="", wall_s=0)
    with pytest.raises(AssertionError, match=r"command: orbitscan plan orbit --levels 1e9"):
        check_outcome(o)
