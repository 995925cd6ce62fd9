"""The camera database on disk: the shipped ``data/cameras.toml`` and a user's file of the same layout."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from orbitscan.core.camera import CameraSpec, parse_camera_database

__all__ = ["find_camera", "load_camera_database"]


def load_camera_database(extra: Path | None = None) -> dict[str, CameraSpec]:
    """The shipped cameras, plus (overriding) those of a user's TOML file if given."""
    text = resources.files("orbitscan.data").joinpath("cameras.toml").read_text(encoding="utf-8")
    db = parse_camera_database(text, "cameras.toml")
    if extra is not None:
        path = Path(extra)
        if not path.is_file():
            raise ValueError(f"camera file {path} does not exist")
        db.update(parse_camera_database(path.read_text(encoding="utf-8"), str(path)))
    return db


def find_camera(key: str, extra: Path | None = None) -> CameraSpec:
    """Look a camera up by key (case-insensitive, '-' and '_' ignored)."""
    db = load_camera_database(extra)

    def norm(s: str) -> str:
        return s.lower().replace("-", "").replace("_", "").replace(" ", "")

    for k, spec in db.items():
        if norm(k) == norm(key):
            return spec
    raise ValueError(f"unknown camera {key!r}; known cameras: {', '.join(sorted(db))}")
