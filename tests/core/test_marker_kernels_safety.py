"""The compiled marker kernels on degenerate input: no crash, no out-of-bounds read, no result.

Compiled code indexes without bounds checks, so a bad index is a segfault (or a silent wrong
read), not an exception. The end-to-end cases run in a subprocess, so that a crash fails the
test instead of the test session; the index arithmetic is also checked on the kernels' plain
Python versions (``py_func``), where numpy raises on an out-of-bounds index.
"""

from __future__ import annotations

import logging
import math
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from numba.core import caching  # type: ignore[import-untyped]

from orbitscan.core.markers import kernels
from orbitscan.core.markers.kernels import jit
from orbitscan.core.markers.params import DetectorTuning

_DEGENERATE_FRAMES = textwrap.dedent(
    """
    import numpy as np
    from orbitscan.core.markers import calibrate_markers, detect_markers
    from orbitscan.sim.synthetic import MARKER_COLOURS, SyntheticParams, make_synthetic_frame

    ref = make_synthetic_frame(
        SyntheticParams(
            width_px=400, height_px=300, colour_rgb=MARKER_COLOURS["red"], n_balls=1,
            n_shadowed=0, radius_px=(40.0, 40.0), n_distractors=0, n_specks=0,
        ),
        seed=99,
    )
    cal = calibrate_markers(ref.image)
    # A tiny frame of marker colour: its one split window has no background pixel.
    print(detect_markers(np.full((3, 41, 3), (210, 30, 25), np.uint8), cal), flush=True)
    # A full frame of shaded marker colour (brightness ramp, as a ball filling the view).
    h, w = 1081, 1921
    shade = np.linspace(0.55, 1.0, w)[None, :, None] * np.linspace(0.8, 1.0, h)[:, None, None]
    frame = np.clip(np.rint(shade * np.array([210, 30, 25])), 0, 255).astype(np.uint8)
    print(detect_markers(frame, cal), flush=True)
    print(detect_markers(frame[:, :, ::-1].copy(), cal, channel_order="bgr"), flush=True)
    """
)


def test_marker_coloured_frames_return_nothing_without_crashing() -> None:
    run = subprocess.run(
        [sys.executable, "-c", _DEGENERATE_FRAMES], capture_output=True, text=True, timeout=600
    )
    assert run.returncode == 0, f"exit {run.returncode}: {run.stderr[-2000:]}"
    assert run.stdout.split() == ["()", "()", "()"], run.stdout


def _edge_points(
    arr: np.ndarray,
    cu: float,
    cv: float,
    s_lo: float,
    s_hi: float,
    *,
    compiled: bool,
) -> tuple[np.ndarray, ...]:
    fn = kernels.edge_points if compiled else kernels.edge_points.py_func
    theta = np.arange(16) * (2.0 * math.pi / 16)
    return tuple(
        fn(
            arr,
            np.arange(3, dtype=np.intp),
            1.0,
            np.array([cu]),
            np.array([cv]),
            np.array([s_lo]),
            np.array([s_hi]),
            np.linspace(0.0, 1.0, 12),
            np.cos(theta),
            np.sin(theta),
            np.array([0.8, -0.4, -0.4], np.float32),
            True,
            4.0,
            0.25,
            1.5,
            0.2,
        )
    )


def test_edge_points_stays_inside_wide_images() -> None:
    # float32(w - 1.001) rounds to w - 1 from w = 32769 on: the bilinear read at x0 + 1 then
    # left the row. Plain Python raises IndexError for that read.
    w = 40000
    arr = np.zeros((5, w, 3), np.uint8)
    arr[:, -8:] = (210, 30, 25)
    ex, _ey, _valid, inside, _con = _edge_points(arr, w - 2.0, 2.0, 0.5, 6.0, compiled=False)
    assert not inside.all()  # rays towards the border leave the image
    assert np.isfinite(ex).all()


def test_edge_points_skips_candidates_with_non_finite_band() -> None:
    arr = np.zeros((40, 60, 3), np.uint8)
    arr[10:30, 20:40] = (210, 30, 25)
    for compiled in (False, True):
        # Not finite, or finite in float64 but beyond float32 (the samples' precision).
        for cu, s_hi in ((30.0, math.inf), (math.nan, 12.0), (30.0, 1e39)):
            with np.errstate(over="ignore", invalid="ignore"):  # py_func's float32 overflow
                _ex, _ey, valid, inside, _con = _edge_points(
                    arr, cu, 20.0, 0.5, s_hi, compiled=compiled
                )
            assert not valid.any()
            assert not inside.any()


def test_moment_refine_skips_non_finite_candidates() -> None:
    arr = np.zeros((40, 60, 3), np.uint8)
    for cu, r in ((math.nan, 5.0), (30.0, math.nan), (30.0, math.inf)):
        _mu, _mv, _mr, ok = kernels.moment_refine.py_func(
            arr,
            np.arange(3, dtype=np.intp),
            1.0,
            np.array([cu]),
            np.array([20.0]),
            np.array([r]),
            *DetectorTuning().moment_ring(),
        )
        assert not ok.any()


_NO_CACHE_LOCATOR = textwrap.dedent(
    """
    import logging
    import numpy as np
    from numba.core import caching

    # As with a read-only install and no writable home: no cache directory is writable.
    def not_writable(self):
        raise PermissionError("read-only")

    caching._CacheLocator.ensure_cache_path = not_writable
    logging.basicConfig(level=logging.WARNING, format="%(name)s %(message)s")
    import orbitscan.core.markers  # noqa: F401  (every CLI verb imports it)
    from orbitscan.core.markers import kernels as k

    assert type(k.edge_points._cache).__name__ == "NullCache"
    ex = np.array([[3.0, 0.0, -3.0, 0.0]])
    ey = np.array([[0.0, 3.0, 0.0, -3.0]])
    print(k.edge_circularity(ex, ey, np.ones((1, 4), np.bool_), np.zeros(1), np.zeros(1)))
    """
)


def test_kernels_import_and_run_when_numba_cannot_cache() -> None:
    run = subprocess.run(
        [sys.executable, "-c", _NO_CACHE_LOCATOR], capture_output=True, text=True, timeout=600
    )
    assert run.returncode == 0, run.stderr[-2000:]
    assert run.stdout.split() == ["[1.]"]
    warnings = [ln for ln in run.stderr.splitlines() if "cannot cache" in ln]
    assert len(warnings) == 1, run.stderr  # once, not once per kernel
    assert warnings[0].startswith("orbitscan.core.markers.kernels.jit")


@jit.cached_njit
def _twice(x: float) -> float:
    return 2.0 * x


def test_kernel_cache_write_failure_is_a_warning(
    monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    # The cache directory was writable at import but is not at the first call's save.
    def fail(self: object) -> None:
        raise PermissionError("read-only cache directory")

    monkeypatch.setattr(caching._CacheLocator, "ensure_cache_path", fail)
    monkeypatch.setattr(jit, "_cache_warned", False)
    with caplog.at_level(logging.WARNING, logger=jit.__name__):
        assert _twice(1.5) == 3.0
    assert any("cannot cache" in r.getMessage() for r in caplog.records)


def test_every_kernel_file_stamps_each_kernels_cache() -> None:
    # numba stamps a cached function with its own source file only: a kernel calling a helper
    # of another kernel file (kernels/common.py) would load stale machine code after that file
    # changed. Each kernel's cache index is stamped with every kernel file instead.
    kernel_files = {p.name for p in Path(jit.__file__).parent.glob("*.py")}
    stamp = jit.package_stamp()
    assert {name for name, _ in stamp} == kernel_files - {"__init__.py", "jit.py"}
    cache = jit._TolerantCache(kernels.edge_points.py_func)
    cache._stamp_with_package()
    assert cache._cache_file._source_stamp == stamp
    # a function outside the package keeps numba's own stamp (its file)
    outside = jit._TolerantCache(_twice.py_func)
    own = outside._cache_file._source_stamp
    outside._stamp_with_package()
    assert outside._cache_file._source_stamp == own
