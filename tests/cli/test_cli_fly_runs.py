"""`orbitscan fly` run folders and faults: refusals before take-off, one line, exit 2."""

from __future__ import annotations

from pathlib import Path

import pytest
from cli_helpers import refused
from hypothesis import given
from hypothesis import strategies as st

from orbitscan.app.faults import parse_fault, parse_faults
from orbitscan.vehicles.faults import Fault


def _earlier_run(run: Path) -> None:
    (run / "images").mkdir(parents=True)
    (run / "images" / "IMG_0001.jpg").write_bytes(b"\xff\xd8")
    (run / "flight.jsonl").write_text('{"t_s":0.0,"kind":"event"}\n', encoding="utf-8")


def test_an_earlier_run_in_out_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    run = tmp_path / "run"
    _earlier_run(run)
    refused(capsys, ["fly", "--out", str(run)], "holds an earlier run", "--resume", "--overwrite")
    assert (run / "images" / "IMG_0001.jpg").is_file()  # nothing deleted


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["--fault", "blur@3"], "unknown fault kind"),
        (["--fault", "kill"], "no @WHEN"),
        (["--fault", "battery@120"], "0 to 100 %"),
        (["--fault", "markers-hidden@40-30"], "T1 < T2"),
        (["--fault", "gust@nan"], "time in seconds"),
        (["--fault", "blur-photo@3", "--fault", "dark-photo@3"], "two photo faults"),
        (["--fault", "kill@5", "--connect", "udpin://0.0.0.0:14540"], "simulator"),
        (["--resume", "X", "--overwrite"], "give one of them"),
        (["--resume", "X", "--shots", "8"], "--shots"),
        (["--resume", "NOPE"], "no fly run to resume"),
    ],
)
def test_bad_run_and_fault_flags(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], expected: str
):
    args = [str(tmp_path / a) if a in ("X", "NOPE") else a for a in args]
    refused(capsys, ["fly", *args], expected)


def test_a_run_without_a_config_cannot_be_resumed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
):
    _earlier_run(tmp_path / "run")
    refused(capsys, ["fly", "--resume", str(tmp_path / "run")], "config.toml")


_FAULTS = st.one_of(
    st.builds(
        Fault, kind=st.sampled_from(["blur-photo", "dark-photo"]), photo=st.integers(1, 10**5)
    ),
    st.builds(
        Fault,
        kind=st.just("battery"),
        battery_frac=st.integers(0, 100).map(lambda p: p / 100),
        t_s=st.integers(0, 3600).map(float),
    ),
    st.builds(Fault, kind=st.sampled_from(["gust", "kill"]), t_s=st.integers(0, 86400).map(float)),
    st.integers(0, 1000).flatmap(
        lambda t: st.builds(
            Fault,
            kind=st.just("markers-hidden"),
            t_s=st.just(float(t)),
            until_s=st.integers(t + 1, t + 1000).map(float),
        )
    ),
)


@given(_FAULTS)
def test_a_fault_reads_back_from_its_spec(fault: Fault) -> None:
    assert parse_fault(fault.spec) == fault


@given(st.text(max_size=40))
def test_any_spec_parses_or_is_refused_in_one_line(spec: str) -> None:
    try:
        parse_faults([spec])
    except ValueError as exc:
        assert "\n" not in str(exc).strip() and str(exc).startswith("--fault")
