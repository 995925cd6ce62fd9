"""The bad inputs of issue 21 (and those the fuzz found) outside the plan and avoid verbs, one
by one: each is one error line and exit code 2 (judged by the fuzz harness, budgets included)."""

from __future__ import annotations

from pathlib import Path

import pytest
from fuzz_helpers import judge, run_cli
from fuzz_sample_files import make_samples


@pytest.fixture(scope="module")
def samples(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, bytes], Path]:
    return make_samples(tmp_path_factory.mktemp("known"))


def _one_error(argv: list[str], needle: str) -> None:
    o = run_cli(argv)
    assert o.rc == 2 and judge(o) is None, (o.rc, judge(o), o.err)
    assert needle in o.err, o.err


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--host", "999.1.1.1"], "--host '999.1.1.1' is not accepted"),
        (["--host", "ground-station.example"], "accepted: an IPv4 address"),
        (["--host", "::1"], "accepted: an IPv4 address (e.g. 127.0.0.1) or localhost"),
        (["--duration", "nan"], "--duration nan is not accepted; accepted: a number from 0"),
        (["--duration", "inf"], "--duration inf is not accepted"),
        (["--duration", "-1"], "(0 = until Ctrl-C)"),
        (["--port", "0", "--duration", "0.01"], "port must be in 1..65535, got 0"),
        (["--video-port", "70000", "--duration", "0.01"], "video_port must be in 0..65535"),
        (["--seed", "-3", "--duration", "0.01"], "--seed -3 is not accepted"),
    ],
)
def test_sitl_refuses(args: list[str], needle: str) -> None:
    _one_error(["sitl", *args], needle)


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--host", "999.1.1.1"], "--host '999.1.1.1' is not accepted"),
        (["--host", "not a host"], "accepted: an IP address (e.g. 127.0.0.1 or ::1) or localhost"),
        (["--seed", "-1"], "--seed -1 is not accepted"),
    ],
)
def test_dashboard_refuses(args: list[str], needle: str, tmp_path: Path) -> None:
    _one_error(["dashboard", "--out", str(tmp_path / "run"), *args], needle)


def test_detect_overlay_naming_a_file(
    samples: tuple[dict[str, bytes], Path], tmp_path: Path
) -> None:
    data, _ = samples
    image = tmp_path / "frame.png"
    image.write_bytes(data["png"])
    calibration = tmp_path / "calibration.toml"
    calibration.write_bytes(data["calibration_toml"])
    taken = tmp_path / "overlay.png"
    taken.write_text("an existing file")
    argv = ["detect", str(image), "--calibration", str(calibration), "--overlay"]
    _one_error([*argv, str(taken)], "is a file; give a folder for the annotated PNGs")
    assert taken.read_text() == "an existing file"
    _one_error([*argv, str(taken / "sub")], "cannot create the folder")
    ok = run_cli([*argv, str(tmp_path / "new" / "overlays")])
    assert ok.rc == 0 and judge(ok) is None, ok.err
    assert (tmp_path / "new" / "overlays" / "frame_markers.png").is_file()


@pytest.mark.parametrize("verb", ["calibrate", "detect"])
def test_a_decompression_bomb_is_refused_before_decoding(
    verb: str, samples: tuple[dict[str, bytes], Path], tmp_path: Path
) -> None:
    data, _ = samples
    bomb = tmp_path / "black.png"
    bomb.write_bytes(data["png_bomb"])  # 546 KiB, 16000 x 12000 px
    cal = tmp_path / "calibration.toml"
    cal.write_bytes(data["calibration_toml"])
    args = ["-o", str(tmp_path / "c.toml")] if verb == "calibrate" else ["--calibration", str(cal)]
    o = run_cli([verb, str(bomb), *args])
    assert o.rc == 2 and judge(o) is None, (judge(o), o.err)
    assert "is 16000 x 12000 px (192 million pixels); accepted: at most 120 million" in o.err
    assert o.peak_growth_b < 200 << 20


@pytest.mark.parametrize("kind", ["png", "jpeg"])
def test_a_truncated_image_is_one_line(
    kind: str, samples: tuple[dict[str, bytes], Path], tmp_path: Path
) -> None:
    data, _ = samples
    image = tmp_path / ("cut.png" if kind == "png" else "cut.jpg")
    image.write_bytes(data[kind][: len(data[kind]) // 2])
    _one_error(
        ["calibrate", str(image), "-o", str(tmp_path / "c.toml")],
        "cannot be decoded (corrupt, truncated or not an image",
    )
    assert not (tmp_path / "c.toml").exists()
