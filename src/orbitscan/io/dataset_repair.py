"""A dataset folder after a crash: what is committed (a row in poses.csv) stays, what a crash
left half-written is set aside, so images/ and every side file agree again.

io/dataset.py writes a photo in this order: the JPEG (atomically), its rows in geo.txt,
reference.csv and colmap_priors/images.txt, and last its poses.csv row, the commit. A process
killed anywhere in that sequence leaves at most one photo half-written: a JPEG and perhaps some
side-file rows without a poses.csv row, or a torn last line, or a ``.tmp``. Opening the folder
again (:func:`repair_dataset`) moves such a JPEG to ``orphans/`` (nothing is deleted that was a
whole photo), drops the side-file rows of photos not committed and the torn line, and removes
the ``.tmp`` files. :func:`check_dataset` lists what disagrees without changing anything.
"""

from __future__ import annotations

import csv
import logging
import re
import shutil
from dataclasses import dataclass, field
from pathlib import Path

from orbitscan.io.atomic import write_text_atomic

__all__ = ["DatasetCheck", "DatasetRepair", "check_dataset", "committed_images", "repair_dataset"]

log = logging.getLogger(__name__)

_IMG_RE = re.compile(r"IMG_(\d{4,})\.jpg$")
# the side files: (path in the run folder, lines of header, lines per photo, name of a photo)
_SIDE_FILES = (
    ("geo.txt", 1, 1, lambda line: line.split(" ", 1)[0]),
    ("reference.csv", 2, 1, lambda line: next(csv.reader([line]))[0]),
    ("colmap_priors/images.txt", 4, 2, lambda line: line.split()[-1] if line.split() else ""),
)


@dataclass(frozen=True, kw_only=True, slots=True)
class DatasetCheck:
    """What disagrees in a dataset folder (all empty: it agrees)."""

    committed: tuple[str, ...]  # images with a poses.csv row, in its order
    missing_images: tuple[str, ...]  # poses.csv rows whose JPEG is missing
    uncommitted_images: tuple[str, ...]  # JPEGs in images/ without a poses.csv row
    side_file_problems: tuple[str, ...]  # "geo.txt: IMG_0003.jpg missing" ...
    torn_lines: tuple[str, ...]  # files whose last line is incomplete
    tmp_files: tuple[str, ...]
    duplicates: tuple[str, ...]  # names with two poses.csv rows

    @property
    def ok(self) -> bool:
        return not (
            self.missing_images
            or self.uncommitted_images
            or self.side_file_problems
            or self.torn_lines
            or self.tmp_files
            or self.duplicates
        )


@dataclass(frozen=True, kw_only=True, slots=True)
class DatasetRepair:
    """What :func:`repair_dataset` changed."""

    orphans: tuple[str, ...] = ()  # JPEGs moved to orphans/
    dropped_rows: tuple[str, ...] = ()  # "reference.csv: IMG_0005.jpg", a torn line ...
    removed_tmp: tuple[str, ...] = ()
    notes: list[str] = field(default_factory=list)

    @property
    def changed(self) -> bool:
        return bool(self.orphans or self.dropped_rows or self.removed_tmp)


def _read(path: Path) -> tuple[list[str], bool]:
    """Lines of a text file (without their ends) and whether its last line was torn."""
    if not path.is_file():
        return [], False
    text = path.read_text(encoding="utf-8", errors="replace")
    torn = bool(text) and not text.endswith("\n")
    lines = text.split("\n")
    lines.pop()  # the part after the last newline: empty, or the torn line
    return lines, torn


def committed_images(run_dir: Path) -> list[str]:
    """Image names with a complete poses.csv row, in order (a torn last line is not one)."""
    lines, _torn = _read(Path(run_dir) / "poses.csv")
    names: list[str] = []
    for line in lines[1:]:
        if line.strip():
            names.append(next(csv.reader([line]))[0])
    return names


def _side_rows(lines: list[str], header: int, per: int) -> list[list[str]]:
    body = lines[header:]
    return [body[i : i + per] for i in range(0, len(body) - per + 1, per)]


def _tmp_files(run_dir: Path) -> list[Path]:
    found = [*run_dir.glob("*.tmp")]
    for sub in ("images", "colmap_priors"):
        if (run_dir / sub).is_dir():
            found += (run_dir / sub).glob("*.tmp")
    return sorted(found)


def check_dataset(run_dir: Path) -> DatasetCheck:
    """Compare images/, poses.csv and the side files of ``run_dir`` (nothing is changed)."""
    run_dir = Path(run_dir)
    names = committed_images(run_dir)
    on_disk = sorted(
        p.name for p in (run_dir / "images").glob("IMG_*.jpg") if _IMG_RE.match(p.name)
    )
    torn = [n for n in ("poses.csv",) if _read(run_dir / n)[1]]
    problems: list[str] = []
    for rel, header, per, name_of in _SIDE_FILES:
        lines, torn_side = _read(run_dir / rel)
        if torn_side:
            torn.append(rel)
        if not names and not lines:
            continue
        have = [name_of(row[0]) for row in _side_rows(lines, header, per)]
        problems += [f"{rel}: {n} missing" for n in names if n not in have]
        problems += [f"{rel}: {n} not committed" for n in have if n not in names]
    return DatasetCheck(
        committed=tuple(names),
        missing_images=tuple(n for n in names if n not in on_disk),
        uncommitted_images=tuple(n for n in on_disk if n not in names),
        side_file_problems=tuple(problems),
        torn_lines=tuple(torn),
        tmp_files=tuple(str(p.relative_to(run_dir)) for p in _tmp_files(run_dir)),
        duplicates=tuple(sorted({n for n in names if names.count(n) > 1})),
    )


def repair_dataset(run_dir: Path) -> DatasetRepair:
    """Make ``run_dir``'s dataset agree again after a crash (see the module); a folder that
    already agrees is not touched."""
    run_dir = Path(run_dir)
    if not (run_dir / "poses.csv").exists() and not (run_dir / "images").is_dir():
        return DatasetRepair()
    removed = []
    for p in _tmp_files(run_dir):
        p.unlink(missing_ok=True)
        removed.append(str(p.relative_to(run_dir)))
    dropped: list[str] = []
    lines, torn = _read(run_dir / "poses.csv")
    if torn:
        dropped.append("poses.csv: a torn last line")
    keep = [lines[0]] if lines else []
    names: list[str] = []
    for line in lines[1:]:
        name = next(csv.reader([line]))[0] if line.strip() else ""
        if name and (run_dir / "images" / name).is_file() and name not in names:
            keep.append(line)
            names.append(name)
        elif line.strip():
            dropped.append(f"poses.csv: {name or line[:40]}")
    if torn or len(keep) != len(lines):
        write_text_atomic(run_dir / "poses.csv", "".join(f"{x}\n" for x in keep))
    for rel, header, per, name_of in _SIDE_FILES:
        side, torn_side = _read(run_dir / rel)
        if not side and not torn_side:
            continue
        rows = _side_rows(side, header, per)
        good = [r for r in rows if name_of(r[0]) in names]
        if torn_side or len(good) != len(rows) or header + per * len(rows) != len(side):
            dropped += [f"{rel}: {name_of(r[0])}" for r in rows if r not in good]
            if torn_side:
                dropped.append(f"{rel}: a torn last line")
            if not good:  # the next photo writes the header again
                (run_dir / rel).unlink()
                continue
            text = "".join(f"{x}\n" for x in side[:header] + [ln for r in good for ln in r])
            write_text_atomic(run_dir / rel, text)
    orphans = []
    for p in sorted((run_dir / "images").glob("IMG_*.jpg")):
        if p.name not in names:
            dest = run_dir / "orphans" / p.name
            dest.parent.mkdir(exist_ok=True)
            k = 1
            while dest.exists():
                k += 1
                dest = dest.with_name(f"{p.stem}-{k}.jpg")
            shutil.move(str(p), dest)
            orphans.append(p.name)
    repair = DatasetRepair(
        orphans=tuple(orphans), dropped_rows=tuple(dropped), removed_tmp=tuple(removed)
    )
    if repair.changed:
        log.warning(
            "dataset %s repaired after a crash: %d uncommitted photo(s) moved to orphans/, "
            "%d row(s) dropped, %d .tmp removed",
            run_dir,
            len(orphans),
            len(dropped),
            len(removed),
        )
    return repair
