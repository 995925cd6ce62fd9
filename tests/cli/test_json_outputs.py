"""Every `--json` of the CLI prints valid JSON: one document, or JSON Lines (one compact object
per line) where the verb says so. Each verb with a --json option runs on a small input here and
its output is parsed; a verb that gains --json without a case here fails the coverage test."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import pytest
import typer

import orbitscan.cli as cli
from orbitscan.cli import main
from orbitscan.core.camera import CameraIntrinsics
from orbitscan.sim.synthetic import SyntheticParams, make_synthetic_frame

# Verbs whose --json prints one compact object per item (README: `detect --json`).
JSON_LINES = {"detect"}

# Verbs whose --json is parsed by a test that runs them on a real flight or reconstruction
# (minutes of simulator or COLMAP work), named here so this file does not repeat it.
PARSED_ELSEWHERE = {
    "fly": "tests/app/test_fly.py::test_short_simulated_mission",
    "reconstruct": "tests/cli/test_cli_reconstruct.py::test_json_report_on_small_orbit",
    "campaign run": "tests/app/campaign/test_campaign_engine.py::"
    "test_resume_runs_only_the_missing_rows_with_the_same_metrics",
    "campaign reconstruct": "tests/cli/test_campaign_reconstruct.py::"
    "test_batch_reconstruction_row_and_json",
    **{
        f"mission {verb}": "tests/sitl/test_mission_verbs.py::"
        "test_planned_orbit_flies_and_its_photos_land_in_a_run_folder"
        for verb in ("upload", "start", "status", "download")
    },
}

AREA = {
    "type": "Polygon",
    "coordinates": [[[9.19, 45.47], [9.1915, 45.47], [9.192, 45.4708], [9.1905, 45.4712],
                     [9.19, 45.47]]],
}  # fmt: skip
WORLD = """
bounds_m = [0, 0, 60, 60]
margin_m = 2.0
[origin]
lat_deg = 45.0
lon_deg = 9.0
[[obstacles]]
type = "tower"
center_m = [30, 30]
radius_m = 2.0
height_m = 40
"""


def _json_verbs() -> set[str]:
    """Every command path (``"plan orbit"``) of the CLI with a ``--json`` option."""
    cli._register_all()
    found: set[str] = set()

    def walk(cmd: object, path: list[str]) -> None:
        opts = [o for p in getattr(cmd, "params", []) for o in getattr(p, "opts", [])]
        if "--json" in opts:
            found.add(" ".join(path))
        for name, sub in getattr(cmd, "commands", {}).items():
            walk(sub, [*path, name])

    walk(typer.main.get_command(cli.app), [])
    return found


def _write_rgb(path: Path, rgb: np.ndarray) -> Path:
    cv2.imwrite(str(path), np.ascontiguousarray(rgb[..., ::-1]))
    return path


def _calibration(tmp: Path) -> tuple[Path, Path]:
    ref = make_synthetic_frame(
        SyntheticParams(width_px=320, height_px=240, n_balls=1, n_shadowed=0,
                        radius_px=(14.0, 14.0), n_distractors=0, n_specks=0),
        seed=3,
    )  # fmt: skip
    ref_path = _write_rgb(tmp / "ref.png", ref.image)
    cal = tmp / "cal.toml"
    assert main(["calibrate", str(ref_path), "-o", str(cal)]) == 0
    return ref_path, cal


def _frames(tmp: Path) -> list[Path]:
    out = []
    for seed in (1, 2):
        f = make_synthetic_frame(
            SyntheticParams(width_px=320, height_px=240, n_balls=3, n_shadowed=1,
                            radius_px=(10.0, 16.0), n_distractors=2, n_specks=3),
            seed=seed,
        )  # fmt: skip
        out.append(_write_rgb(tmp / f"frame{seed}.png", f.image))
    return out


def _pose_points(tmp: Path) -> Path:
    from orbitscan.core.frames import transform_points, world_from_camera

    k = CameraIntrinsics.from_sensor(sensor_width_mm=6.17, sensor_height_mm=4.55, focal_mm=3.61,
                                     width_px=4000, height_px=3000)  # fmt: skip
    pose = world_from_camera([0.0, -20.0, 10.0], math.pi / 2, math.radians(-25.0))
    rng = np.random.default_rng(0)
    pts = rng.uniform([-8, -8, 0], [8, 8, 6], (30, 3))
    uv = k.project(transform_points(np.linalg.inv(pose), pts))
    path = tmp / "points.csv"
    rows = "\n".join(",".join(f"{v:.6f}" for v in r) for r in np.hstack([pts, uv]))
    path.write_text("x,y,z,u,v\n" + rows)
    return path


def _photo_pair(tmp: Path) -> tuple[Path, Path]:
    """Two textured views of a tilted plane (a homography apart), enough for the relative pose."""
    rng = np.random.default_rng(4)
    tex = cv2.resize(rng.integers(0, 255, (60, 80, 3), dtype=np.uint8), (640, 480),
                     interpolation=cv2.INTER_CUBIC)  # fmt: skip
    tex = cv2.GaussianBlur(tex, (0, 0), 1.0)
    h = np.array([[0.98, 0.03, 12.0], [-0.02, 1.0, 6.0], [2e-5, 1e-5, 1.0]])
    other = cv2.warpPerspective(tex, h, (640, 480), borderMode=cv2.BORDER_REFLECT)
    return _write_rgb(tmp / "a.png", tex), _write_rgb(tmp / "b.png", other)


def _cases(tmp: Path) -> dict[str, Callable[[], list[str]]]:
    """A small input for each verb's --json (built lazily: only the verb being run pays)."""

    def poly() -> str:
        path = tmp / "area.geojson"
        path.write_text(json.dumps(AREA))
        return str(path)

    def world() -> str:
        path = tmp / "world.toml"
        path.write_text(WORLD)
        return str(path)

    def detect() -> list[str]:
        _ref, cal = _calibration(tmp)
        return ["detect", *map(str, _frames(tmp)), "--calibration", str(cal), "--json"]

    def calibrate() -> list[str]:
        ref, _cal = _calibration(tmp)
        return ["calibrate", str(ref), "-o", str(tmp / "c2.toml"), "--json"]

    def pose_relative() -> list[str]:
        a, b = _photo_pair(tmp)
        return ["pose", "relative", str(a), str(b), "--camera", "phantom4", "--json"]

    return {
        "cameras": lambda: ["cameras", "--json"],
        "calibrate": calibrate,
        "detect": detect,
        "avoid": lambda: [
            "avoid",
            "--world",
            world(),
            "--start",
            "5,5,10",
            "--goal",
            "55,55,10",
            "--json",
        ],
        "track": lambda: [
            "track",
            "--route",
            "short",
            "--video",
            "160x120",
            "--out",
            str(tmp / "track"),
            "--json",
        ],
        "plan height": lambda: [
            "plan",
            "height",
            "--camera",
            "phantom4",
            "--gsd",
            "1cm",
            "--json",
        ],
        "plan angle": lambda: [
            "plan",
            "angle",
            "--camera",
            "phantom4",
            "--height",
            "30",
            "--near",
            "20",
            "--far",
            "60",
            "--width",
            "20",
            "--json",
        ],
        "plan orbit": lambda: [
            "plan",
            "orbit",
            "--camera",
            "phantom4",
            "--center",
            "45.47,9.19",
            "--radius",
            "4",
            "--gsd",
            "2mm",
            "--json",
        ],
        "plan survey": lambda: [
            "plan",
            "survey",
            "--camera",
            "phantom4",
            "--polygon",
            poly(),
            "--gsd",
            "5cm",
            "--json",
        ],
        "plan markers": lambda: [
            "plan",
            "markers",
            "--camera",
            "phantom4",
            "--center",
            "45.47,9.19",
            "--radius",
            "1",
            "--standoff",
            "3",
            "--height",
            "3",
            "--gimbal-pitch",
            "-35",
            "--detect-width",
            "640",
            "--json",
        ],
        "sim preview": lambda: [
            "sim",
            "preview",
            "--width",
            "160",
            "-o",
            str(tmp / "preview.png"),
            "--json",
        ],
        "sim scenes": lambda: ["sim", "scenes", "--json"],
        "pose": lambda: [
            "pose",
            "--camera",
            "phantom4",
            "--points",
            str(_pose_points(tmp)),
            "--json",
        ],
        "pose relative": pose_relative,
    }


def test_every_json_verb_has_a_case(tmp_path: Path) -> None:
    verbs = _json_verbs()
    assert {"detect", "plan markers", "cameras"} <= verbs  # the walk sees the CLI
    covered = set(_cases(tmp_path)) | set(PARSED_ELSEWHERE)
    assert verbs - covered == set(), "verbs with --json and no parse test"
    assert covered - verbs == set(), "cases for verbs that have no --json"


def _parse(verb: str, out: str) -> list[object]:
    if verb in JSON_LINES:
        lines = out.splitlines()
        assert lines and all(line.strip() for line in lines)
        docs = [json.loads(line) for line in lines]
        assert all(isinstance(d, dict) for d in docs)
        assert all(line == json.dumps(d, separators=(",", ":")) for line, d in zip(
            lines, docs, strict=True))  # compact: one object per line  # fmt: skip
        return docs
    return [json.loads(out)]  # one document, whatever its layout


# the tracking run flies the short route in the simulator (~15 s of CPU)
SLOW = {"track"}


@pytest.mark.parametrize(
    "verb",
    [
        pytest.param(v, marks=pytest.mark.slow) if v in SLOW else v
        for v in sorted(_cases(Path(".")))
    ],
    ids=lambda v: v.replace(" ", "_"),
)
def test_json_output_parses(verb: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    args = _cases(tmp_path)[verb]()
    capsys.readouterr()
    code = main(args)
    out = capsys.readouterr().out
    assert code == 0, out
    docs = _parse(verb, out)
    if verb == "detect":
        assert len(docs) == 2 and all("markers" in d for d in docs)  # type: ignore[operator]
