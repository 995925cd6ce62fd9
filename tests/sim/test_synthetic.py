"""The synthetic marker frame generator: shapes, ground truth and determinism."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from orbitscan.sim.synthetic import MARKER_COLOURS, SyntheticParams, make_synthetic_frame


def _small(**kw: object) -> SyntheticParams:
    base = dict(width_px=480, height_px=360, radius_px=(8.0, 14.0), n_balls=5, n_shadowed=2)
    base.update(kw)
    return SyntheticParams(**base)  # type: ignore[arg-type]


def test_frame_shape_truth_and_determinism() -> None:
    a = make_synthetic_frame(_small(), seed=3)
    b = make_synthetic_frame(_small(), seed=3)
    c = make_synthetic_frame(_small(), seed=4)
    assert a.image.shape == (360, 480, 3) and a.image.dtype == np.uint8
    assert np.array_equal(a.image, b.image)
    assert not np.array_equal(a.image, c.image)
    assert len(a.balls) == 5
    assert sum(ball.shadowed for ball in a.balls) >= 2
    kinds = {k for _, _, k in a.distractors}
    assert {"elongated", "square", "irregular", "speck"} <= kinds


def test_ball_pixels_have_marker_hue_and_are_darker_in_shadow() -> None:
    f = make_synthetic_frame(_small(jpeg_quality=0, noise_sigma=0.0, specular=False), seed=1)
    colour = np.asarray(MARKER_COLOURS["red"], float)
    for ball in f.balls:
        px = f.image[round(ball.v), round(ball.u)].astype(float)
        cos = px @ colour / (np.linalg.norm(px) * np.linalg.norm(colour))
        assert cos > 0.97
    lit = [f.image[round(b.v), round(b.u)].sum() for b in f.balls if not b.shadowed]
    dark = [f.image[round(b.v), round(b.u)].sum() for b in f.balls if b.shadowed]
    assert max(dark) < min(lit)


def test_touching_and_border_balls() -> None:
    f = make_synthetic_frame(
        _small(n_balls=4, n_shadowed=0, n_touching_pairs=1, n_border_balls=1), seed=2
    )
    pair = [b for b in f.balls if not b.partial][:2]
    gap = (
        np.hypot(pair[0].u - pair[1].u, pair[0].v - pair[1].v)
        - pair[0].radius_px
        - pair[1].radius_px
    )
    assert 0.0 <= gap <= 0.61
    assert sum(b.partial for b in f.balls) == 1


def test_bad_params_raise() -> None:
    with pytest.raises(ValueError, match="n_shadowed"):
        SyntheticParams(n_balls=2, n_shadowed=3)
    with pytest.raises(ValueError, match="radius_px"):
        SyntheticParams(radius_px=(5.0, 2.0))


_LOADED_AFTER = """
import sys
import {module}
{call}
print(",".join(m for m in ("mujoco", "orbitscan.vehicles") if m in sys.modules))
"""


def _loaded_after(module: str, call: str = "") -> str:
    """The heavy modules loaded in a fresh interpreter by importing ``module`` and ``call``."""
    code = _LOADED_AFTER.format(module=module, call=call)
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return run.stdout.strip()


def test_drawing_a_frame_loads_neither_mujoco_nor_a_vehicle() -> None:
    draw = (
        "orbitscan.sim.synthetic.make_synthetic_frame(orbitscan.sim.synthetic.SyntheticParams("
        "width_px=64, height_px=48, n_balls=1, n_shadowed=0, radius_px=(4.0, 5.0)))"
    )
    assert _loaded_after("orbitscan.sim.synthetic", draw) == ""
    # the probe sees MuJoCo where it is imported
    assert _loaded_after("orbitscan.sim.world") == "mujoco"
