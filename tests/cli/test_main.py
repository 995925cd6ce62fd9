"""`orbitscan.cli.main`, the error edge: every kind of exception gives one line and its exit code."""

from __future__ import annotations

import errno
import json
import tomllib
from pathlib import Path

import cv2
import numpy as np
import pydantic
import pytest
import shapely
import shapely.errors

import orbitscan.cli.cameras as cameras_cli
from orbitscan.cli import main


def _geos_error() -> BaseException:
    try:
        shapely.from_wkt("POLYGON((0 0, 1")
    except shapely.errors.ShapelyError as exc:
        return exc
    raise AssertionError("shapely accepted a broken WKT")


def _cv2_error() -> BaseException:
    try:
        cv2.cvtColor(np.zeros((0, 0), np.uint8), cv2.COLOR_BGR2GRAY)
    except cv2.error as exc:
        return exc
    raise AssertionError("OpenCV converted an empty image")


def _toml_error() -> BaseException:
    try:
        tomllib.loads("a = = 1")
    except tomllib.TOMLDecodeError as exc:
        return exc
    raise AssertionError


def _json_error() -> BaseException:
    try:
        json.loads("{")
    except json.JSONDecodeError as exc:
        return exc
    raise AssertionError


class _Model(pydantic.BaseModel):
    height_m: float


def _pydantic_error() -> BaseException:
    try:
        _Model.model_validate({"height_m": "tall\nand wide"})
    except pydantic.ValidationError as exc:
        return exc
    raise AssertionError


def _raising(monkeypatch: pytest.MonkeyPatch, exc: BaseException) -> None:
    """Make `orbitscan cameras` raise ``exc`` from inside the verb."""

    def boom(*_args: object, **_kwargs: object) -> None:
        raise exc

    monkeypatch.setattr(cameras_cli, "load_camera_database", boom)


USER_ERRORS = [
    (MemoryError(), "out of memory"),
    (MemoryError("Unable to allocate 2.6 TiB"), "out of memory (Unable to allocate 2.6 TiB)"),
    (ValueError("--height nan is not accepted; accepted: 0 to 500 m"), "--height nan"),
    (ValueError("two\nlines"), "two; lines"),
    (FileNotFoundError(errno.ENOENT, "No such file or directory", "x.toml"), "'x.toml'; check"),
    (FileNotFoundError("unknown scene 'moon'"), "unknown scene 'moon'"),
    (FileExistsError(errno.EEXIST, "File exists", "out"), "File exists: 'out'; choose another"),
    (IsADirectoryError(errno.EISDIR, "Is a directory", "d"), "Is a directory: 'd'; give a file"),
    (NotADirectoryError(errno.ENOTDIR, "Not a directory", "f/x"), "Not a directory: 'f/x'"),
    (PermissionError(errno.EACCES, "Permission denied", "/root/x"), "Permission denied"),
    (OSError(errno.ENOSPC, "No space left on device", "big.jpg"), "No space left on device"),
    (OSError(errno.EADDRINUSE, "Address already in use"), "choose another port"),
    (UnicodeDecodeError("utf-8", b"\xff", 0, 1, "invalid start byte"), "not UTF-8 text"),
    (RuntimeError("[reconstruction.cc:995] files do not exist"), "COLMAP failed: [reconstruction"),
]


@pytest.mark.parametrize(("exc", "expected"), USER_ERRORS, ids=lambda v: type(v).__name__)
def test_user_error_is_one_line_and_exit_2(
    exc: BaseException,
    expected: str,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    _raising(monkeypatch, exc)
    assert main(["cameras"]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("orbitscan: error: ")
    assert expected in lines[0]


@pytest.mark.parametrize(
    ("make", "expected"),
    [
        (_geos_error, "invalid geometry"),
        (_cv2_error, "image processing failed (OpenCV: "),
        (_toml_error, "not valid TOML (Invalid value (at line 1"),
        (_json_error, "not valid JSON (Expecting property name"),
        (_pydantic_error, "invalid settings: height_m: Input should be a valid number"),
    ],
    ids=["geos", "cv2", "toml", "json", "pydantic"],
)
def test_library_errors_are_one_line_and_exit_2(
    make, expected: str, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:  # type: ignore[no-untyped-def]
    _raising(monkeypatch, make())
    assert main(["cameras"]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("orbitscan: error: "), lines
    assert expected in lines[0]


@pytest.mark.parametrize(
    "exc",
    [
        KeyError("zz"),
        IndexError("list index out of range"),
        TypeError("bad\ntype"),
        RuntimeError("x"),
    ],
    ids=lambda v: type(v).__name__,
)
def test_bug_is_one_line_exit_1_and_traceback_saved(
    exc: BaseException,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    _raising(monkeypatch, exc)
    assert main(["cameras", "--json"]) == 1
    out, err = capsys.readouterr()
    lines = err.splitlines()
    assert out == "" and len(lines) == 1, err
    prefix = f"orbitscan: internal error: {type(exc).__name__}: "
    assert lines[0].startswith(prefix) and "Traceback" not in err
    saved = Path(lines[0].rsplit("traceback saved to ", 1)[1].rstrip(")"))
    assert saved.parent == tmp_path / "cache" / "orbitscan"
    text = saved.read_text()
    assert text.startswith("orbitscan cameras --json\n")
    assert "Traceback (most recent call last)" in text and "in boom" in text


def test_traceback_goes_to_the_temp_folder_when_the_cache_is_not_writable(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("")
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker))
    monkeypatch.setenv("TMPDIR", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    monkeypatch.setattr("tempfile.tempdir", None)
    _raising(monkeypatch, KeyError("zz"))
    assert main(["cameras"]) == 1
    line = capsys.readouterr().err.strip()
    saved = Path(line.rsplit("traceback saved to ", 1)[1].rstrip(")"))
    assert saved.parent == tmp_path / "tmp" and saved.name.startswith("orbitscan-crash-")


def test_keyboard_interrupt_exits_130(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    _raising(monkeypatch, KeyboardInterrupt())
    assert main(["cameras"]) == 130
    assert "Traceback" not in capsys.readouterr().err


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["nosuch"], "No such command 'nosuch'; see 'orbitscan --help'"),
        (["sim", "preview", "--width", "abc"], "Invalid value for '--width'"),
        (["sim", "preview", "--width", "5"], "see 'orbitscan sim preview --help'"),
        (["plan", "orbit"], "Missing option '--camera'"),
        (["cameras", "--bogus"], "No such option: --bogus"),
    ],
)
def test_usage_errors_are_one_line_and_exit_2(
    argv: list[str], expected: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 2
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("orbitscan: error: "), lines
    assert expected in lines[0]


def test_help_and_no_args(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--help"]) == 0
    assert "Usage" in capsys.readouterr().out
    assert main([]) == 0
