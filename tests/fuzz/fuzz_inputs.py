"""Hostile values and damaged files for the fuzz suite: what a typo, a new user, a wrong unit or a
broken disk hands the CLI.

Files are drawn as :class:`FileSpec` values (a kind and how to damage it), shown as such when
an example fails, and written into the example's own folder by :class:`FileMaker`.
"""

from __future__ import annotations

import math
import re
import shutil
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from hypothesis import strategies as st

__all__ = [
    "HOSTILE_INTS",
    "HOSTILE_NUMBERS",
    "HOSTILE_TEXT",
    "INPUT_KINDS",
    "OUTPUT_KINDS",
    "FileMaker",
    "FileSpec",
    "file_specs",
    "is_non_finite",
    "text_values",
]

# For float options and the string options that hold numbers (--gsd 2mm, --center LAT,LON).
HOSTILE_NUMBERS = (
    "nan", "NaN", "inf", "-inf", "+inf", "1e400", "-1", "0", "-0", "1e-9", "-1e-9", "1e9",
    "1e300", "-1e300", "", " ", "abc", "1,2", "1,2,3", "nan,nan", "inf,0", "1e300,1e300",
    "2 parsecs", "3mm", "3 mm", "0.01mm", "1e9km", "-2cm", "nanm", "infmm", "0x10", "1_000",
    "1e", "--", "½", "٣", "9" * 400,
)  # fmt: skip
HOSTILE_INTS = (
    "-1", "0", "1", "2", "3", "65536", "2147483648", "4294967297", "99999999999999999999999",
    "-99999999999999999999", "1e9", "1.5", "nan", "inf", "", "abc", "0x10", "9" * 400,
)  # fmt: skip
HOSTILE_TEXT = (
    "", " ", "abc", "nan", "inf", "-1", "0", "1,2", "1,2,3", "nan,nan", "2 parsecs", "3mm",
    "x" * 5000, "é∂ø", "..", "/", "-", "\t", "a\nb", "[red]x[/]", "%s%n", "{}", "$(true)",
    "default\x7f", "DEFAULT", " default",
)  # fmt: skip

# No NUL (no real argv holds one) and no lone surrogates (not encodable).
_ARGV_CHARS = st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00")


def text_values() -> st.SearchStrategy[str]:
    return st.text(_ARGV_CHARS, max_size=40)


def is_non_finite(value: str) -> bool:
    """Does some comma-separated part of ``value`` read as a NaN or an infinity (with or without
    a unit)?  The CLI must refuse those wherever a number is expected."""
    for part in value.split(","):
        m = re.fullmatch(
            r"\s*([-+]?(?:nan|inf|infinity|\d*\.?\d+(?:e[-+]?\d+)?))\s*[a-z]*\s*", part, re.I
        )
        if m is None:
            continue
        try:
            x = float(m.group(1))
        except ValueError:
            continue
        if not math.isfinite(x):
            return True
    return False


# -- files -----------------------------------------------------------------------------------

# Input kinds: name -> file name in the example folder ("run" is a folder).
INPUT_KINDS: Mapping[str, str] = {
    "camera_toml": "cameras.toml",
    "polygon_geojson": "area.geojson",
    "world_toml": "world.toml",
    "world_geojson": "world.geojson",
    "map": "grid.map",
    "scen": "grid.map.scen",
    "fly_toml": "fly.toml",
    "calibration_toml": "calibration.toml",
    "png": "frame.png",
    "jpeg": "frame.jpg",
    "scene_toml": "scene.toml",
    "plan": "mission.plan",
    "flight_jsonl": "flight.jsonl",
    "route_toml": "route.toml",
    "points_csv": "points.csv",
    "lines_csv": "lines.csv",
    "run": "run",
    "campaign_toml": "campaign.toml",
}
# Output kinds: name -> the suffixes a good name has.
OUTPUT_KINDS: Mapping[str, tuple[str, ...]] = {
    "png_out": (".png",),
    "export_out": (".plan", ".kml", ".csv", ".geojson"),
    "toml_out": (".toml",),
    "dir_out": ("",),
}
_TEXT_KINDS = {k for k in INPUT_KINDS if k not in ("png", "jpeg", "run")}
# Kinds whose every value number means something: a NaN in one must be refused.
_ALL_NUMBERS_MATTER = {
    "camera_toml", "polygon_geojson", "world_toml", "world_geojson", "map", "scen", "fly_toml",
    "calibration_toml", "scene_toml", "route_toml", "points_csv", "lines_csv", "campaign_toml",
}  # fmt: skip

INPUT_VARIANTS = (
    "valid", "truncated", "random", "flipped", "number", "drop_line", "other_kind", "empty",
    "missing", "directory", "wrong_suffix", "latin1", "bomb",
)  # fmt: skip
RUN_VARIANTS = (
    "valid", "poses_truncated", "poses_random", "poses_number", "poses_drop_line", "no_poses",
    "image_truncated", "image_random", "image_png", "image_empty", "no_images", "images_empty",
    "images_is_file", "flight_random", "flight_truncated", "mesh_random", "run_is_file",
    "missing",
)  # fmt: skip
OUTPUT_VARIANTS = (
    "fresh", "fresh", "wrong_suffix", "existing_file", "existing_dir", "missing_parent",
    "parent_is_file", "long_name", "empty",
)  # fmt: skip
_NUMBER = re.compile(r"(?<![\w.])-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?(?![\w.])")
_NUMBER_REPLACEMENTS = (
    "nan", "inf", "-inf", "-1", "0", "1e300", "-1e300", "1e9", "1e-9", "99999999999", "0.0",
    "-0.5", "1e6", "100000",
)  # fmt: skip


@dataclass(frozen=True)
class FileSpec:
    """A file (or folder) to write for one option: its kind and how it is damaged."""

    kind: str
    variant: str = "valid"
    cut: float = 0.5  # where to truncate, as a fraction of the length
    data: bytes = b""  # random bytes, or the bytes written over the sample
    pick: int = 0  # which number / line / other kind / suffix
    replacement: str = "nan"


def file_specs(kind: str) -> st.SearchStrategy[FileSpec]:
    """Every way of giving a file of ``kind``: valid, or damaged in one way."""
    if kind in OUTPUT_KINDS:
        variants = OUTPUT_VARIANTS
    elif kind == "run":
        variants = RUN_VARIANTS
    else:
        variants = INPUT_VARIANTS
    return st.builds(
        FileSpec,
        kind=st.just(kind),
        variant=st.sampled_from(variants),
        cut=st.floats(0.0, 1.0),
        data=st.binary(max_size=600),
        pick=st.integers(0, 10_000),
        replacement=st.sampled_from(_NUMBER_REPLACEMENTS),
    )


def _truncate(data: bytes, cut: float) -> bytes:
    return data[: min(len(data) - 1, int(len(data) * cut))] if data else b""


def _flip(data: bytes, noise: bytes, pick: int) -> bytes:
    if not data or not noise:
        return data
    start = pick % len(data)
    out = bytearray(data)
    for i, b in enumerate(noise[:32]):
        out[(start + 97 * i) % len(out)] = b
    return bytes(out)


def _value_numbers(text: str) -> list[re.Match[str]]:
    """The numbers of ``text`` that are values: not in a # comment, not inside a string."""
    out = []
    for m in _NUMBER.finditer(text):
        line_start = text.rfind("\n", 0, m.start()) + 1
        before = text[line_start : m.start()]
        if "#" not in before and before.count('"') % 2 == 0:
            out.append(m)
    return out


def _replace_number(text: str, pick: int, replacement: str) -> tuple[str, str]:
    """``text`` with one value number replaced, and where (``key = old``), or "" if none."""
    hits = _value_numbers(text)
    if not hits:
        return text, ""
    m = hits[pick % len(hits)]
    line_start = text.rfind("\n", 0, m.start()) + 1
    line_end = text.find("\n", m.end())
    line = text[line_start : line_end if line_end >= 0 else len(text)].strip()
    return text[: m.start()] + replacement + text[m.end() :], f"{line[:60]!r}: {m.group(0)}"


def _drop_line(text: str, pick: int) -> str:
    lines = text.splitlines(keepends=True)
    if not lines:
        return text
    del lines[pick % len(lines)]
    return "".join(lines)


class FileMaker:
    """Writes the files of one example into ``folder`` from the session's valid ``samples``."""

    def __init__(self, folder: Path, samples: Mapping[str, bytes], run_sample: Path) -> None:
        self.folder = folder
        self.samples = samples
        self.run_sample = run_sample
        self._n = 0
        # The files given a NaN or an infinity where a value was: exit 0 then is a lie.
        self.non_finite: list[str] = []

    def _fresh(self, name: str) -> Path:
        self._n += 1
        d = self.folder / f"f{self._n}"
        d.mkdir()
        return d / name

    def make(self, spec: FileSpec) -> str:
        if spec.kind in OUTPUT_KINDS:
            return self._output(spec)
        if spec.kind == "run":
            return str(self._run(spec))
        return str(self._input(spec))

    def _damaged(self, spec: FileSpec) -> bytes:
        data = self.samples[spec.kind]
        v = spec.variant
        if v == "truncated":
            return _truncate(data, spec.cut)
        if v == "random":
            return spec.data
        if v == "flipped":
            return _flip(data, spec.data, spec.pick)
        if v == "empty":
            return b""
        if v == "other_kind":
            others = sorted(k for k in self.samples if k != spec.kind)
            return self.samples[others[spec.pick % len(others)]]
        if v == "latin1":
            return b"\xff\xfe" + data
        if v == "bomb":
            return self.samples["png_bomb"]
        if spec.kind in _TEXT_KINDS and v in ("number", "drop_line"):
            text = data.decode("utf-8")
            if v == "number":
                text, where = _replace_number(text, spec.pick, spec.replacement)
                if where and spec.kind in _ALL_NUMBERS_MATTER and is_non_finite(spec.replacement):
                    self.non_finite.append(
                        f"{INPUT_KINDS[spec.kind]} {where} -> {spec.replacement}"
                    )
                return text.encode("utf-8")
            return _drop_line(text, spec.pick).encode("utf-8")
        return data  # valid (and number / drop_line of a binary kind)

    def _input(self, spec: FileSpec) -> Path:
        name = INPUT_KINDS[spec.kind]
        if spec.variant == "wrong_suffix":
            name = Path(name).stem + (".txt", ".bin", "")[spec.pick % 3]
        path = self._fresh(name)
        if spec.variant == "missing":
            return path
        if spec.variant == "directory":
            path.mkdir()
            return path
        path.write_bytes(self._damaged(spec))
        return path

    def _output(self, spec: FileSpec) -> str:
        suffixes = OUTPUT_KINDS[spec.kind]
        suffix = suffixes[spec.pick % len(suffixes)]
        v = spec.variant
        if v == "empty":
            return ""
        if v == "long_name":
            return str(self._fresh("x" * 300 + suffix))
        if v == "wrong_suffix":
            suffix = (".txt", ".jpg", ".png", "")[spec.pick % 4] if suffix else ".png"
        path = self._fresh(f"out{suffix}")
        if v == "existing_file":
            path.write_bytes(b"already here\n")
        elif v == "existing_dir":
            path.mkdir()
        elif v == "missing_parent":
            path = path.parent / "new" / "deeper" / path.name
        elif v == "parent_is_file":
            blocker = path.parent / "a-file"
            blocker.write_text("x")
            path = blocker / path.name
        return str(path)

    def _run(self, spec: FileSpec) -> Path:
        run = self._fresh("run")
        v = spec.variant
        if v == "missing":
            return run
        if v == "run_is_file":
            run.write_text("not a folder")
            return run
        shutil.copytree(self.run_sample, run)
        images = sorted((run / "images").glob("*.jpg"))
        image = images[spec.pick % len(images)]
        poses = run / "poses.csv"
        text = poses.read_text(encoding="utf-8")
        if v == "poses_truncated":
            poses.write_bytes(_truncate(text.encode(), spec.cut))
        elif v == "poses_random":
            poses.write_bytes(spec.data)
        elif v == "poses_number":  # a NaN there is a missing value: no lie to leave the row out
            poses.write_text(_replace_number(text, spec.pick, spec.replacement)[0])
        elif v == "poses_drop_line":
            poses.write_text(_drop_line(text, spec.pick))
        elif v == "no_poses":
            poses.unlink()
        elif v == "image_truncated":
            image.write_bytes(_truncate(image.read_bytes(), spec.cut))
        elif v == "image_random":
            image.write_bytes(spec.data)
        elif v == "image_png":
            image.write_bytes(self.samples["png"])
        elif v == "image_empty":
            image.write_bytes(b"")
        elif v == "no_images":
            shutil.rmtree(run / "images")
        elif v == "images_empty":
            for p in images:
                p.unlink()
        elif v == "images_is_file":
            shutil.rmtree(run / "images")
            (run / "images").write_text("x")
        elif v == "flight_random":
            (run / "flight.jsonl").write_bytes(spec.data)
        elif v == "flight_truncated":
            f = run / "flight.jsonl"
            f.write_bytes(_truncate(f.read_bytes(), spec.cut))
        elif v == "mesh_random":
            (run / "truth" / "object.ply").write_bytes(spec.data)
        return run
