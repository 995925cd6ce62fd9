"""A dataset killed at any point of its write sequence: poses.csv and images/ still agree."""

from __future__ import annotations

import contextlib
import errno
import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from PIL import Image

import orbitscan.io.atomic as atomic
import orbitscan.io.dataset as dataset
from orbitscan.core.planning.route import GeodeticOrigin
from orbitscan.core.telemetry import Photo, Telemetry
from orbitscan.io.cameras import find_camera
from orbitscan.io.dataset import DatasetWriter, read_poses_csv
from orbitscan.io.dataset_repair import check_dataset, committed_images, repair_dataset

SPEC = find_camera("phantom4")
ORIGIN = GeodeticOrigin(lat_deg=45.0, lon_deg=9.0, alt_m=100.0)


def _photo(i: int) -> Photo:
    rng = np.random.default_rng(i)
    tel = Telemetry(
        t_s=2.0 * i,
        position_in_world=np.array([5.0 * np.cos(i), 5.0 * np.sin(i), 4.0]),
        velocity_in_world=np.zeros(3),
        yaw=0.3 * i,
        gimbal_pitch=-0.5,
    )
    return Photo(
        image=rng.integers(0, 255, (12, 16, 3), dtype=np.uint8),
        t_s=2.0 * i,
        intrinsics=SPEC.intrinsics.scaled(16, 12),
        telemetry=tel,
        exposure_s=0.002,
    )


class _Killed(BaseException):
    """The process dies here (a BaseException: nothing in the writer catches it)."""


@contextlib.contextmanager
def _kill_at(step: int, cut: float) -> Iterator[list[int]]:
    """Die at the ``step``-th write primitive the dataset writer calls: an append written up to
    ``cut`` of its text (a torn line), or an atomic replace before or after its rename."""
    calls = [0]
    append, replace = atomic.append_durable, os.replace

    def torn_append(path: Path, text: str, *, header: str | None = None) -> None:
        calls[0] += 1
        if calls[0] == step:
            whole = (header if not Path(path).exists() else "") + text
            with Path(path).open("a", encoding="utf-8", newline="") as fh:
                fh.write(whole[: int(cut * len(whole))])
            raise _Killed
        append(path, text, header=header)

    def dying_replace(src: str | Path, dst: str | Path) -> None:
        calls[0] += 1
        if calls[0] == step and cut < 0.5:
            raise _Killed  # before the rename: the .tmp stays
        replace(src, dst)
        if calls[0] == step:
            raise _Killed

    mp = pytest.MonkeyPatch()
    mp.setattr(dataset, "append_durable", torn_append)
    mp.setattr(atomic.os, "replace", dying_replace)
    try:
        yield calls
    finally:
        mp.undo()


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    before=st.integers(0, 3),
    step=st.integers(1, 7),
    cut=st.floats(0.0, 1.0),
)
def test_killed_anywhere_in_the_write_sequence_the_dataset_agrees(
    tmp_path_factory: pytest.TempPathFactory, before: int, step: int, cut: float
) -> None:
    with pytest.MonkeyPatch.context() as mp:
        # what is on the disk after a power cut is not what this tests (a killed process
        # keeps what it wrote): skip the flushes, which make the examples slow
        mp.setattr(atomic.os, "fsync", lambda fd: None)
        _kill_and_reopen(tmp_path_factory.mktemp("run"), before, step, cut)


def _kill_and_reopen(run: Path, before: int, step: int, cut: float) -> None:
    w = DatasetWriter(run, camera=SPEC, origin=ORIGIN)
    for i in range(before):
        w.add(_photo(i))
    with _kill_at(step, cut), contextlib.suppress(_Killed):
        w.add(_photo(before))
        w.add(_photo(before + 1))
    raw = check_dataset(run)
    # before any repair: every committed photo is whole, and at most one is half-written
    assert raw.missing_images == () and raw.duplicates == ()
    for name in raw.committed:
        with Image.open(run / "images" / name) as im:
            im.load()
    assert len(raw.uncommitted_images) <= 1
    assert len(raw.committed) >= before
    # opening the folder again (resume) repairs it; numbering continues after the committed
    w2 = DatasetWriter(run, camera=SPEC, origin=ORIGIN)
    assert check_dataset(run).ok, check_dataset(run)
    assert w2.count == len(raw.committed)
    w2.add(_photo(9))
    w2.close()
    after = check_dataset(run)
    assert after.ok, after
    assert list(after.committed) == [f"IMG_{k:04d}.jpg" for k in range(1, len(raw.committed) + 2)]
    assert [r["image"] for r in read_poses_csv(run / "poses.csv")] == list(after.committed)
    assert not list(run.rglob("*.tmp"))


def test_repair_sets_an_uncommitted_photo_aside_and_drops_its_rows(tmp_path: Path) -> None:
    w = DatasetWriter(tmp_path, camera=SPEC, origin=ORIGIN)
    w.add(_photo(0))
    w.add(_photo(1))
    w.close()
    poses = (tmp_path / "poses.csv").read_text(encoding="utf-8").splitlines(keepends=True)
    # the kill came after the side files' rows of photo 2, before its poses.csv row
    (tmp_path / "poses.csv").write_text("".join(poses[:-1]) + poses[-1][:10], encoding="utf-8")
    (tmp_path / "images" / "IMG_0003.jpg.tmp").write_bytes(b"")
    bad = check_dataset(tmp_path)
    assert not bad.ok and bad.uncommitted_images == ("IMG_0002.jpg",)
    assert bad.torn_lines == ("poses.csv",) and bad.tmp_files == ("images/IMG_0003.jpg.tmp",)
    fixed = repair_dataset(tmp_path)
    assert fixed.orphans == ("IMG_0002.jpg",)
    assert (tmp_path / "orphans" / "IMG_0002.jpg").is_file()
    assert "geo.txt: IMG_0002.jpg" in fixed.dropped_rows
    assert check_dataset(tmp_path).ok
    assert committed_images(tmp_path) == ["IMG_0001.jpg"]
    assert repair_dataset(tmp_path).changed is False  # a folder that agrees is left alone


def test_a_full_disk_leaves_no_tmp_and_raises_the_first_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    w = DatasetWriter(tmp_path, camera=SPEC, origin=ORIGIN)
    w.add(_photo(0))

    def full(self: object, fp: object, *a: object, **k: object) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(Image.Image, "save", full)
    with pytest.raises(OSError) as info:
        w.add(_photo(1))
    assert info.value.errno == errno.ENOSPC
    assert not list(tmp_path.rglob("*.tmp"))
    monkeypatch.undo()
    assert check_dataset(tmp_path).ok and committed_images(tmp_path) == ["IMG_0001.jpg"]
