"""report.html and plots from a flight log: the page states the summary it was given, every
figure it links is a readable PNG with content, and the plots are drawn from the log and the
scene (a plot that ignored its input would fail here)."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray
from PIL import Image

from orbitscan.io.flightlog import FlightLog
from orbitscan.io.reconstruct import ReconstructionReport
from orbitscan.io.reconstruct.section import SECTION_BEGIN, SECTION_END, embed_in_run_report
from orbitscan.io.report import FIGURES, write_report
from orbitscan.sim.scene import load_scene

# Matplotlib's tab10 colours the plots use for one thing each.
TAB_RED = (214, 39, 40)  # markers and the marker trajectory (top view)
TAB_ORANGE = (255, 127, 14)  # the true errors (errors plot)
TAB_PURPLE = (148, 103, 189)  # corrections per shot (loops plot)


@dataclass(frozen=True)
class RingScene:
    """The two things the report reads of a scene: markers on a ring around the origin."""

    radius_m: float
    n: int = 8

    @property
    def object_centre_in_world(self) -> NDArray[np.float64]:
        return np.zeros(3)

    def markers_in_world(self) -> NDArray[np.float64]:
        a = np.linspace(0.0, 2 * math.pi, self.n, endpoint=False)
        return np.stack([self.radius_m * np.cos(a), self.radius_m * np.sin(a), 0.3 + 0 * a], 1)


def _write_log(path: Path, *, corrections: bool = True) -> None:
    """40 frames on an arc of radius 4.5 m, a photo every 5th, a stick correction every 7th
    (unless ``corrections`` is False), and two summaries."""
    with FlightLog(path) as log:
        for k in range(40):
            a = -math.pi / 2 + k * 0.05
            pos = [4.5 * math.cos(a), 4.5 * math.sin(a), 4.0]
            log.write(
                "frame",
                k * 0.5,
                true_position=pos,
                true_heading=a + math.pi,
                heading_error=0.01 * math.sin(k),
                distance_error_m=0.02 * math.cos(k),
                decision="servo" if k % 6 else "gated",
            )
            if k % 5 == 0:
                log.write(
                    "photo", k * 0.5, image=f"IMG_{k // 5 + 1:04d}.jpg", position_in_world=pos
                )
            if corrections and k % 7 == 0:
                log.write("command", k * 0.5, command="Stick", yaw=0.1, roll=0.0)
        log.write("event", 10.0, message="summary", images=99, land_reason="old summary")
        log.write("event", 20.0, message="summary", images=8, intended_distance_m=2.0)


def _report(
    tmp_path: Path,
    name: str,
    *,
    scene: object = None,
    summary: dict[str, object] | None = None,
    corrections: bool = True,
) -> tuple[Path, str]:
    """A logged flight in ``tmp_path/name`` and its report page's text."""
    run = tmp_path / name
    _write_log(run / "flight.jsonl", corrections=corrections)
    page = write_report(run, scene=scene, summary=summary)
    return run, page.read_text(encoding="utf-8")


def _rgb(path: Path) -> NDArray[np.int16]:
    with Image.open(path) as im:
        return np.asarray(im.convert("RGB"), dtype=np.int16)


def _pixels_of(path: Path, colour: tuple[int, int, int], tol: int = 12) -> int:
    """How many pixels of the PNG are within ``tol`` of ``colour`` in every channel."""
    return int(np.all(np.abs(_rgb(path) - np.array(colour)) <= tol, axis=2).sum())


@pytest.fixture(scope="module")
def with_scene(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    return _report(tmp_path_factory.mktemp("report"), "with_scene", scene=load_scene())


@pytest.fixture(scope="module")
def without_scene(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    return _report(tmp_path_factory.mktemp("report"), "without_scene")


def test_page_states_the_summary_it_was_given(tmp_path: Path) -> None:
    summary = {
        "land_reason": "battery <low>",
        "landed": False,
        "images": 8,
        "radial_error_rms_m": 0.0123456,
        "spacing_cv": float("nan"),
    }
    _, text = _report(tmp_path, "given", summary=summary)
    assert "<h1>Flight report: given</h1>" in text
    rows = dict(re.findall(r"<tr><th>(.*?)</th><td>(.*?)</td></tr>", text))
    assert rows == {
        "land_reason": "battery &lt;low&gt;",  # escaped, not markup
        "landed": "False",
        "images": "8",
        "radial_error_rms_m": "0.01235",  # four significant digits
        "spacing_cv": "nan",
    }
    assert "old summary" not in text and "99" not in rows.values()


def test_page_without_a_summary_takes_the_last_one_of_the_log(
    without_scene: tuple[Path, str],
) -> None:
    _, text = without_scene
    rows = dict(re.findall(r"<tr><th>(.*?)</th><td>(.*?)</td></tr>", text))
    assert rows["images"] == "8" and rows["intended_distance_m"] == "2"
    assert "land_reason" not in rows  # only the earlier summary had it


def test_every_linked_plot_is_a_readable_png_with_content(
    with_scene: tuple[Path, str],
) -> None:
    run, text = with_scene
    linked = re.findall(r'<img src="([^"]+)"', text)
    assert linked == [f"plots/{name}" for name, _, _ in FIGURES]
    assert sorted(p.name for p in (run / "plots").iterdir()) == sorted(n for n, _, _ in FIGURES)
    captions = re.findall(r"<figcaption>(.*?)</figcaption>", text)
    assert len(captions) == len(linked) and all(captions)
    for src in linked:
        with Image.open(run / src) as im:
            assert im.format == "PNG"
            im.verify()
        pixels = _rgb(run / src)
        assert pixels.shape[0] > 200 and pixels.shape[1] > 200
        # Not a blank canvas: a good share of the image is not the white background.
        assert (pixels.min(axis=2) < 200).mean() > 0.01, src
        assert pixels.std() > 10.0, src


def test_top_view_draws_the_markers(
    with_scene: tuple[Path, str], without_scene: tuple[Path, str], tmp_path: Path
) -> None:
    assert _pixels_of(with_scene[0] / "plots" / "top_view.png", TAB_RED) > 200
    assert _pixels_of(without_scene[0] / "plots" / "top_view.png", TAB_RED) == 0
    small, _ = _report(tmp_path, "ring2", scene=RingScene(radius_m=2.0))
    large, _ = _report(tmp_path, "ring3", scene=RingScene(radius_m=3.0))
    a, b = _rgb(small / "plots" / "top_view.png"), _rgb(large / "plots" / "top_view.png")
    assert a.shape == b.shape and np.any(a != b)  # moved markers move the drawing
    # Two markers: no closed curve through them, but the markers are still drawn.
    pair, _ = _report(tmp_path, "pair", scene=RingScene(radius_m=2.0, n=2))
    assert _pixels_of(pair / "plots" / "top_view.png", TAB_RED) > 0


def test_true_errors_only_with_a_scene(
    with_scene: tuple[Path, str], without_scene: tuple[Path, str]
) -> None:
    assert _pixels_of(with_scene[0] / "plots" / "errors.png", TAB_ORANGE) > 100
    assert _pixels_of(without_scene[0] / "plots" / "errors.png", TAB_ORANGE) == 0


def test_corrections_are_drawn_from_the_stick_commands(
    without_scene: tuple[Path, str], tmp_path: Path
) -> None:
    assert _pixels_of(without_scene[0] / "plots" / "loops.png", TAB_PURPLE) > 100
    calm, _ = _report(tmp_path, "calm", corrections=False)
    assert _pixels_of(calm / "plots" / "loops.png", TAB_PURPLE) == 0


def test_reconstruction_section_goes_into_the_flight_page(
    without_scene: tuple[Path, str], tmp_path: Path
) -> None:
    """``orbitscan reconstruct`` puts its section into the page the flight wrote: inside the
    body, after the figures, which stay as they were."""
    page = tmp_path / "report.html"
    page.write_text(without_scene[1], encoding="utf-8")
    report = ReconstructionReport(
        images_total=8,
        images_registered=8,
        models=1,
        model_sizes=[8],
        unregistered=[],
        reprojection_error_px=0.4,
        points=4321,
        mean_track_length=3.5,
        wall_s=12.0,
        stage_wall_s={"features": 2.0},
        matcher="sequential",
        pairs=24,
        focal_prior_px=900.0,
        focal_px=900.0,
        problems=[],
        suggestions=[],
    )
    assert embed_in_run_report(page, report)
    text = page.read_text(encoding="utf-8")
    begin, end = text.index(SECTION_BEGIN), text.index(SECTION_END)
    assert text.index("</figure>") < begin < end < text.rindex("</body>")
    assert "<td>4321</td>" in text[begin:end] and "Reconstruction (COLMAP): complete" in text
    assert text.replace(text[begin : end + len(SECTION_END) + 1], "") == without_scene[1]


def test_an_empty_flight_still_gets_a_page(tmp_path: Path) -> None:
    run = tmp_path / "empty"
    with FlightLog(run / "flight.jsonl") as log:
        log.write("event", 0.0, message="summary", images=0, land_reason="preflight failed")
    text = write_report(run, scene=load_scene()).read_text(encoding="utf-8")
    assert "<td>preflight failed</td>" in text
    for name, _, _ in FIGURES:
        with Image.open(run / "plots" / name) as im:
            im.verify()
