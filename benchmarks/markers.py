"""Marker detection benchmark: default vs paper vs cv2.SimpleBlobDetector vs cv2.HoughCircles.

Synthetic frames (orbitscan.sim.synthetic) at 4000x3000 and 1920x1080 with known ball centres:
textured ground, 8 shaded balls (3 inside a sun shadow), same-coloured elongated/square/irregular
distractors, specks below the size limit, blur, noise and JPEG. One OpenCV thread. Prints
``name: value unit`` lines; timings are medians (the CPU is shared). The default detector's
compiled (numba) kernels are made ready once before any timing, so no frame time includes
compilation: ``jit_cache_load_s`` is that warm-up in this process (a load of numba's on-disk
cache; ``jit_cache_misses`` counts the kernels it had to compile instead), ``jit_compile_s``
the same warm-up in a subprocess with an empty temporary cache, i.e. a first run's compilation.

Then (``sim_`` lines) real simulator frames of the shipped scenes (default, backlit,
distractors, and the default with orange balls) at 640x480 and 1600x1200 from 8 bearings around the start orbit, calibrated from the
simulated reference photo as the mission does; required balls are those of radius >= 3 px with
>= 90 % of their disc showing.

Then (``distractors_`` lines) frames of :mod:`orbitscan.sim.distractors`: balls among capsules
(round ends of a ball's size), squares, irregular blobs and specks of the marker colour, in sun
and shade, at 4000x3000 and 1920x1080, for red, orange, yellow, blue and magenta, detected with
the size limits `orbitscan detect` takes from the calibration (a reference photo of one ball at
the frames' scale). Seeds 0-2 were used to tune the detector (and seeds 200-215 at 1920x1080 its
coverage shape tests, issue 14); the ``heldout`` lines (seeds 100-) and the ``fresh`` lines
(seeds 300-, ``--fresh-seeds``) were seeds it was never tuned on until session 10 tuned its
recall on seeds 300-331 at 1920x1080; the ``unseen`` lines (seeds 600-, ``--unseen-seeds``) were
seeds nobody tuned on until session 11 tuned on seeds 600-631 at 1920x1080 (shaded balls beside
sunlit ground, circles fitted around smaller shapes); the ``new`` lines (seeds 900-,
``--new-seeds``) were seeds nobody tuned on until session 12 tuned on seeds 900-931 at 1920x1080
(flat squares, circles half over ground, a capsule end beside an end); the ``latest`` lines
(seeds 1000-, ``--latest-seeds``) were seeds nobody tuned on until session 13 tuned on seeds
1000-1031 at 1920x1080 (notched blobs; and 900-931, 600-631: a lobed blob, a notched one, a
shaded ball beside its shadow); the ``heldout13`` lines (seeds 1100-, ``--heldout13-seeds``) were
seeds nobody tuned on until session 13 (D15) measured its misses on seeds 1100-1131 at 1920x1080
and 1100-1107 at 4000x3000, and session 14 (D16) tuned on its 1920x1080 misses (seeds 1114 and
1126: shaded balls beside sunlit ground); the ``heldout13b`` lines (seeds 1200-,
``--heldout13b-seeds``) were seeds nobody tuned on until session 14 (D16) tuned on seeds
1200-1231 at 1920x1080 (a shaded ball whose ground ring is half in a shadow; a second look's
false blob); the ``heldout14`` lines (seeds 1300-, ``--heldout14-seeds``) are seeds nobody tuned
on. False positives are counted by the kind of distractor they sit on.

Run: ``.venv/bin/python benchmarks/markers.py [--frames N] [--no-sim] [--sim-only]
[--no-compile] [--no-distractors] [--distractor-seeds N] [--fresh-seeds N] [--unseen-seeds N]
[--new-seeds N] [--latest-seeds N] [--heldout13-seeds N] [--heldout13b-seeds N]
[--heldout14-seeds N] [--distractor-size WxH]``
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import Any

import cv2
import numpy as np

from orbitscan.core.markers import (
    DetectionParams,
    MarkerCalibration,
    calibrate_markers,
    detect_markers,
    params_for_image,
    radius_limits_from_geometry,
)
from orbitscan.sim.distractors import DistractorParams, make_distractor_frame
from orbitscan.sim.synthetic import (
    MARKER_COLOURS,
    SyntheticFrame,
    SyntheticParams,
    make_reference_frame,
    make_synthetic_frame,
)


@dataclass(frozen=True)
class Setup:
    width: int
    height: int
    radius_px: tuple[float, float]
    speck_px: tuple[float, float]
    params: DetectionParams


SETUPS = (
    Setup(
        4000, 3000, (12.0, 30.0), (1.0, 3.0), DetectionParams(min_radius_px=8.0, max_radius_px=60.0)
    ),
    Setup(
        1920, 1080, (7.0, 15.0), (0.8, 2.0), DetectionParams(min_radius_px=4.5, max_radius_px=30.0)
    ),
)


def _median_ms(fn: Callable[[], object], repeats: int) -> tuple[float, object]:
    times = []
    out: object = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(times)), out


def _match(frame: SyntheticFrame, centres: list[tuple[float, float]]) -> dict[int, float]:
    """Detection index -> centre error of the ball it is matched to (nearest, greedy)."""
    matched: dict[int, float] = {}
    for b in frame.balls:
        best, best_d = -1, max(3.0, 0.3 * b.radius_px)
        for i, (u, v) in enumerate(centres):
            d = math.hypot(u - b.u, v - b.v)
            if i not in matched and d < best_d:
                best, best_d = i, d
        if best >= 0:
            matched[best] = best_d
    return matched


def _score(
    frame: SyntheticFrame, centres: list[tuple[float, float]]
) -> tuple[int, int, list[float]]:
    """(matched balls, detections, centre errors of the matched balls)."""
    errors = list(_match(frame, centres).values())
    return len(errors), len(centres), errors


def _chroma_grey(image: np.ndarray, cal: MarkerCalibration) -> np.ndarray:
    """Greyscale 'markerness' (projection on the marker chroma) for the OpenCV baselines."""
    w = cal.chroma_direction
    m = (w / np.abs(w).max()).astype(np.float32).reshape(1, 3)
    return cv2.transform(image, m)


def _blob(
    image: np.ndarray, cal: MarkerCalibration, p: DetectionParams
) -> list[tuple[float, float]]:
    grey = _chroma_grey(image, cal)
    bp = cv2.SimpleBlobDetector_Params()  # type: ignore[attr-defined]
    bp.filterByColor = True
    bp.blobColor = 255
    bp.minThreshold, bp.maxThreshold, bp.thresholdStep = 20, 200, 10
    bp.filterByArea = True
    bp.minArea = math.pi * p.min_radius_px**2
    bp.maxArea = math.pi * p.max_radius_px**2
    bp.filterByCircularity = True
    bp.minCircularity = 0.8
    bp.filterByConvexity = True
    bp.minConvexity = 0.9
    bp.filterByInertia = True
    bp.minInertiaRatio = 0.6
    kps = cv2.SimpleBlobDetector_create(bp).detect(grey)  # type: ignore[attr-defined]
    return [(float(k.pt[0]), float(k.pt[1])) for k in kps]


def _hough(
    image: np.ndarray, cal: MarkerCalibration, p: DetectionParams
) -> list[tuple[float, float]]:
    grey = cv2.GaussianBlur(_chroma_grey(image, cal), (0, 0), 1.0)
    circles = cv2.HoughCircles(
        grey,
        cv2.HOUGH_GRADIENT,
        dp=1,
        minDist=2.0 * p.min_radius_px,
        param1=80,
        param2=18,
        minRadius=int(p.min_radius_px),
        maxRadius=int(p.max_radius_px),
    )
    if circles is None:
        return []
    return [(float(c[0]), float(c[1])) for c in circles[0]]


REPEATS = {"default": 9, "paper": 3, "simpleblob": 2, "hough": 1}


def _run(
    name: str, image: np.ndarray, cal: MarkerCalibration, p: DetectionParams
) -> list[tuple[float, float]]:
    if name in ("default", "paper"):
        found = detect_markers(image, cal, method=name, params=p)  # type: ignore[arg-type]
        return [(m.u, m.v) for m in found]
    if name == "simpleblob":
        return _blob(image, cal, p)
    return _hough(image, cal, p)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--frames", type=int, default=4, help="frames per resolution")
    ap.add_argument("--no-sim", action="store_true", help="skip the simulator section")
    ap.add_argument("--sim-only", action="store_true", help="only the simulator section")
    ap.add_argument(
        "--no-compile", action="store_true", help="skip jit_compile_s (a fresh compile, ~30 s)"
    )
    ap.add_argument("--no-distractors", action="store_true", help="skip the distractor frames")
    ap.add_argument(
        "--distractor-seeds", type=int, default=4, help="held-out seeds per colour and size"
    )
    ap.add_argument(
        "--fresh-seeds", type=int, default=4, help="fresh seeds (300-) per colour and size"
    )
    ap.add_argument(
        "--unseen-seeds",
        type=int,
        default=4,
        help="seeds nobody tuned on (600-), per colour and size",
    )
    ap.add_argument(
        "--new-seeds",
        type=int,
        default=4,
        help="seeds nobody tuned on (900-), per colour and size",
    )
    ap.add_argument(
        "--latest-seeds",
        type=int,
        default=4,
        help="seeds nobody tuned on (1000-), per colour and size",
    )
    ap.add_argument(
        "--heldout13-seeds",
        type=int,
        default=4,
        help="seeds measured in session 13 (1100-), per colour and size",
    )
    ap.add_argument(
        "--heldout13b-seeds",
        type=int,
        default=4,
        help="seeds nobody tuned on (1200-), per colour and size",
    )
    ap.add_argument(
        "--heldout14-seeds",
        type=int,
        default=4,
        help="seeds nobody tuned on (1300-), per colour and size",
    )
    ap.add_argument(
        "--distractor-size",
        choices=("4000x3000", "1920x1080"),
        help="only this size's distractor frames (both by default)",
    )
    ap.add_argument("--warm-up-only", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    cv2.setNumThreads(1)
    seconds, misses = _warm_up()
    if args.warm_up_only:  # the jit_compile_s subprocess
        print(f"warm_up_s: {seconds:.3f} s {misses}")
        return
    print(f"jit_cache_load_s: {seconds:.2f} s")
    print(f"jit_cache_misses: {misses}")
    if not args.no_compile:
        print(f"jit_compile_s: {_compile_seconds():.2f} s")
    if not args.sim_only:
        _synthetic(args.frames)
        if not args.no_distractors:
            _distractors(
                args.distractor_seeds,
                args.fresh_seeds,
                args.unseen_seeds,
                args.new_seeds,
                args.latest_seeds,
                args.heldout13_seeds,
                args.heldout13b_seeds,
                args.heldout14_seeds,
                size=args.distractor_size,
            )
    if not args.no_sim:
        _sim()


def _warm_up() -> tuple[float, int]:
    """Run the default detector on a small frame, 8- and 16-bit: numba compiles (or loads its
    on-disk cache of) the kernels on first use, which must not count as frame time.

    Returns the seconds taken and the number of kernel signatures compiled rather than loaded.
    Exits when a ball is missed: then not every kernel ran (the moment kernel only runs for
    accepted balls) and frame times could include compilation.
    """
    import importlib
    import pkgutil

    from orbitscan.core.markers import kernels

    t0 = time.perf_counter()
    f = make_synthetic_frame(
        SyntheticParams(width_px=320, height_px=240, n_balls=3, radius_px=(8.0, 12.0)), seed=0
    )
    cal = calibrate_markers(f.image, point=(f.balls[0].u, f.balls[0].v))
    for image in (f.image, f.image.astype(np.uint16) * 257):
        found = detect_markers(image, cal)
        k, _n, _errs = _score(f, [(m.u, m.v) for m in found])
        if k != len(f.balls):
            sys.exit(f"warm-up frame ({image.dtype}): {k} of {len(f.balls)} balls found")
    seconds = time.perf_counter() - t0
    modules = [
        importlib.import_module(m.name)
        for m in pkgutil.iter_modules(kernels.__path__, kernels.__name__ + ".")
    ]
    dispatchers = {
        id(obj): obj
        for mod in modules
        for obj in vars(mod).values()
        if hasattr(obj, "stats") and hasattr(obj, "py_func")
    }
    misses = sum(sum(d.stats.cache_misses.values()) for d in dispatchers.values())
    return seconds, misses


def _compile_seconds() -> float:
    """The warm-up in a fresh process with an empty numba cache directory (a real compile)."""
    with tempfile.TemporaryDirectory(prefix="orbitscan-numba-") as cache:
        run = subprocess.run(
            [sys.executable, __file__, "--warm-up-only"],
            env={**os.environ, "NUMBA_CACHE_DIR": cache},
            capture_output=True,
            text=True,
            check=True,
        )
    for line in run.stdout.splitlines():
        if line.startswith("warm_up_s:"):
            _key, seconds, _unit, misses = line.split()
            if int(misses) == 0:
                raise RuntimeError("the compile subprocess loaded cached kernels: no compile time")
            return float(seconds)
    raise RuntimeError(f"no warm-up time from the compile subprocess: {run.stdout!r}")


def _orange_scene() -> Any:
    """The default scene with orange balls (the mission benchmark's second colour): a hue
    near the grass's dry patches, where small noisy balls lose edge points."""
    import tomllib

    import tomli_w

    from orbitscan.sim.scene import default_scene_path, parse_scene

    doc = tomllib.loads(default_scene_path().read_text(encoding="utf-8"))
    doc["name"] = "orange"
    doc["markers"]["rgb"] = [235, 110, 20]
    return parse_scene(tomli_w.dumps(doc), source="orange")


def _sim() -> None:
    from orbitscan.sim.scene import load_scene
    from orbitscan.vehicles.sim_frames import render_orbit_frames, score_orbit_frame

    bearings = (180.0, 225.0, 270.0, 315.0, 0.0, 45.0, 90.0, 135.0)
    for scene_name in ("default", "backlit", "distractors", "orange"):
        scene = _orange_scene() if scene_name == "orange" else load_scene(scene_name)
        for size in ((640, 480), (1600, 1200)):
            tag = f"{scene_name}_{size[0]}x{size[1]}"
            ref, frames = render_orbit_frames(scene, size, bearings)
            h, w = ref.shape[:2]
            cal = calibrate_markers(ref, point=((w - 1) / 2, (h - 1) / 2))
            f0 = frames[0]
            geometry = DetectionParams(
                min_radius_px=2.5,
                radius_limits=radius_limits_from_geometry(
                    f0.intrinsics,
                    height_m=f0.height_m,
                    gimbal_pitch=f0.gimbal_pitch,
                    ball_radius_m=scene.marker_radius_m,
                ),
            )
            for variant, params in (("default", None), ("geometry", geometry)):
                found = req = fp = 0
                errors: list[float] = []
                times = []
                for f in frames:
                    ms, out = _median_ms(partial(detect_markers, f.image, cal, params=params), 3)
                    times.append(ms)
                    ms_ = out if isinstance(out, tuple) else ()
                    c = np.array([[m.u, m.v] for m in ms_], float).reshape(-1, 2)
                    k, n, n_fp, errs = score_orbit_frame(f, c)
                    found, req, fp = found + k, req + n, fp + n_fp
                    errors += errs
                dets = found + fp
                name = f"sim_{variant}_{tag}"
                mean_e = np.mean(errors) if errors else float("nan")
                max_e = np.max(errors) if errors else float("nan")
                print(f"{name}_median_ms: {float(np.median(times)):.2f} ms")
                print(f"{name}_recall: {found / max(req, 1):.3f} ({found}/{req})")
                print(f"{name}_precision: {found / max(dets, 1):.3f}")
                print(f"{name}_false_positives: {fp}")
                print(f"{name}_mean_centre_error_px: {mean_e:.3f} px")
                print(f"{name}_max_centre_error_px: {max_e:.3f} px")


def _synthetic(n_frames: int) -> None:
    ref = make_synthetic_frame(
        SyntheticParams(
            width_px=800,
            height_px=600,
            n_balls=1,
            n_shadowed=0,
            radius_px=(60.0, 60.0),
            n_distractors=0,
            n_specks=0,
        ),
        seed=1000,
    )
    cal = calibrate_markers(ref.image)
    for setup in SETUPS:
        tag = f"{setup.width}x{setup.height}"
        frames = [
            make_synthetic_frame(
                SyntheticParams(
                    width_px=setup.width,
                    height_px=setup.height,
                    n_balls=8,
                    n_shadowed=3,
                    radius_px=setup.radius_px,
                    speck_radius_px=setup.speck_px,
                    n_distractors=6,
                    n_specks=12,
                ),
                seed=seed,
            )
            for seed in range(n_frames)
        ]
        floor = []
        for f in frames:
            flat = f.image.reshape(f.image.shape[0], -1)
            floor.append(_median_ms(partial(cv2.countNonZero, flat), 15)[0])
        floor_ms = float(np.median(floor))
        print(f"memory_floor_{tag}_median_ms: {floor_ms:.2f} ms")
        for name, reps in REPEATS.items():
            times, found, total, dets, errors = [], 0, 0, 0, []
            for f in frames:
                ms, out = _median_ms(partial(_run, name, f.image, cal, setup.params), reps)
                centres = out if isinstance(out, list) else []
                k, n_det, errs = _score(f, centres)
                times.append(ms)
                found += k
                total += len(f.balls)
                dets += n_det
                errors += errs
            med = float(np.median(times))
            print(f"{name}_{tag}_median_ms: {med:.2f} ms")
            print(f"{name}_{tag}_recall: {found / max(total, 1):.3f}")
            print(f"{name}_{tag}_precision: {found / max(dets, 1):.3f}")
            print(
                f"{name}_{tag}_mean_centre_error_px: {np.mean(errors) if errors else float('nan'):.3f} px"
            )
            print(
                f"{name}_{tag}_max_centre_error_px: {np.max(errors) if errors else float('nan'):.3f} px"
            )
            print(f"{name}_{tag}_ratio_to_memory_floor: {med / floor_ms:.1f} x")


TUNING_SEEDS = (0, 1, 2)  # the detector's continuation test was tuned on these
HELDOUT_SEED0 = 100
FRESH_SEED0 = 300  # tuned on in session 10 (300-331, 1920x1080; 200-215 before, shape tests)
UNSEEN_SEED0 = 600  # tuned on in session 11 (600-631, 1920x1080)
NEW_SEED0 = 900  # tuned on in session 12 (900-931, 1920x1080)
LATEST_SEED0 = 1000  # tuned on in session 13 (1000-1031, 1920x1080)
HELDOUT13_SEED0 = 1100  # misses measured in session 13, tuned on in 14 (1114, 1126 at 1920x1080)
HELDOUT13B_SEED0 = 1200  # tuned on in session 14 (1200-1231, 1920x1080)
HELDOUT14_SEED0 = 1300  # nobody tuned on these


def _distractors(
    n_heldout: int,
    n_fresh: int,
    n_unseen: int = 0,
    n_new: int = 0,
    n_latest: int = 0,
    n_heldout13: int = 0,
    n_heldout13b: int = 0,
    n_heldout14: int = 0,
    size: str | None = None,
) -> None:
    """Recall, precision, centre error and time on the distractor frames, tuning and held-out
    seeds apart; false positives by kind."""
    sizes = {"4000x3000": ((4000, 3000), (12.0, 30.0)), "1920x1080": ((1920, 1080), (7.0, 15.0))}
    splits = {
        "tuning": TUNING_SEEDS,
        "heldout": tuple(range(HELDOUT_SEED0, HELDOUT_SEED0 + n_heldout)),
        "fresh": tuple(range(FRESH_SEED0, FRESH_SEED0 + n_fresh)),
        "unseen": tuple(range(UNSEEN_SEED0, UNSEEN_SEED0 + n_unseen)),
        "new": tuple(range(NEW_SEED0, NEW_SEED0 + n_new)),
        "latest": tuple(range(LATEST_SEED0, LATEST_SEED0 + n_latest)),
        "heldout13": tuple(range(HELDOUT13_SEED0, HELDOUT13_SEED0 + n_heldout13)),
        "heldout13b": tuple(range(HELDOUT13B_SEED0, HELDOUT13B_SEED0 + n_heldout13b)),
        "heldout14": tuple(range(HELDOUT14_SEED0, HELDOUT14_SEED0 + n_heldout14)),
    }
    for tag, ((w, h), rr) in sizes.items():
        if size is not None and tag != size:
            continue
        r_ref = math.sqrt(rr[0] * rr[1])  # the reference photo's ball, at the frames' scale
        for split, seeds in splits.items():
            if not seeds:
                continue
            found = total = dets = 0
            errors: list[float] = []
            times: list[float] = []
            kinds: dict[str, int] = {}
            for colour in MARKER_COLOURS.values():
                ref = make_reference_frame(w, h, colour, r_ref)
                cal = calibrate_markers(ref.image, point=(ref.balls[0].u, ref.balls[0].v))
                params = params_for_image(cal, w)
                for seed in seeds:
                    f = make_distractor_frame(
                        DistractorParams(width_px=w, height_px=h, colour_rgb=colour, radius_px=rr),
                        seed=seed,
                    )
                    ms, out = _median_ms(partial(detect_markers, f.image, cal, params=params), 3)
                    markers = out if isinstance(out, tuple) else ()
                    centres = [(m.u, m.v) for m in markers]
                    k, n_det, errs = _score(f, centres)
                    for u, v in _unmatched(f, centres):
                        kind = min(f.distractors, key=lambda d: math.hypot(d[0] - u, d[1] - v))[2]
                        kinds[kind] = kinds.get(kind, 0) + 1
                    times.append(ms)
                    found, total, dets = found + k, total + len(f.balls), dets + n_det
                    errors += errs
            name = f"distractors_{split}_{tag}"
            print(f"{name}_frames: {len(seeds) * len(MARKER_COLOURS)}")
            print(f"{name}_median_ms: {float(np.median(times)):.2f} ms")
            print(f"{name}_recall: {found / max(total, 1):.3f} ({found}/{total})")
            print(f"{name}_precision: {found / max(dets, 1):.3f} ({found}/{dets})")
            print(f"{name}_mean_centre_error_px: {np.mean(errors):.3f} px")
            print(f"{name}_max_centre_error_px: {np.max(errors):.3f} px")
            fp = ", ".join(f"{k} {v}" for k, v in sorted(kinds.items())) or "none"
            print(f"{name}_false_positives_by_kind: {fp}")


def _unmatched(
    frame: SyntheticFrame, centres: list[tuple[float, float]]
) -> list[tuple[float, float]]:
    """The detections that are no ball."""
    matched = _match(frame, centres)
    return [c for i, c in enumerate(centres) if i not in matched]


if __name__ == "__main__":
    main()
