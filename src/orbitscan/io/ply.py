"""One PLY writer: binary little-endian points or triangle meshes, optionally coloured."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["write_ply"]

_PROPERTY = {"<f4": "float", "<f8": "double"}


def write_ply(
    path: Path,
    vertices: ArrayLike,
    *,
    faces: ArrayLike | None = None,
    colours: ArrayLike | None = None,
    precision: str = "<f4",
) -> None:
    """Write vertices (N, 3), optional RGB ``colours`` (N, 3) uint8 and triangles (M, 3).

    ``precision`` is ``"<f4"`` (float, for clouds) or ``"<f8"`` (double, for reference meshes
    that must not lose millimetres far from the origin). The file is written next to ``path`` and
    renamed over it, so a reader sees the old file or the new one, never half of one.

    >>> import tempfile, trimesh
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = Path(d) / "t.ply"
    ...     write_ply(p, [[0, 0, 0], [1, 0, 0], [0, 1, 0]], faces=[[0, 1, 2]], precision="<f8")
    ...     m = trimesh.load(p, force="mesh")
    >>> len(m.vertices), len(m.faces)
    (3, 1)
    """
    if precision not in _PROPERTY:
        raise ValueError(f"precision must be one of {sorted(_PROPERTY)}, got {precision!r}")
    v = np.asarray(vertices, dtype=float).reshape(-1, 3)
    kind = _PROPERTY[precision]
    fields: list[tuple[str, str, int]] = [("xyz", precision, 3)]
    header = f"ply\nformat binary_little_endian 1.0\nelement vertex {len(v)}\n"
    header += "".join(f"property {kind} {a}\n" for a in "xyz")
    if colours is not None:
        fields.append(("rgb", "u1", 3))
        header += "property uchar red\nproperty uchar green\nproperty uchar blue\n"
    f = None if faces is None else np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if f is not None:
        header += f"element face {len(f)}\nproperty list uchar int vertex_indices\n"
    header += "end_header\n"
    rec = np.empty(len(v), dtype=fields)
    rec["xyz"] = v
    if colours is not None:
        rec["rgb"] = np.asarray(colours, dtype=np.uint8).reshape(-1, 3)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("wb") as fh:
        fh.write(header.encode("ascii"))
        fh.write(rec.tobytes())
        if f is not None:
            tri = np.empty(len(f), dtype=[("n", "u1"), ("idx", "<i4", 3)])
            tri["n"] = 3
            tri["idx"] = f
            fh.write(tri.tobytes())
    os.replace(tmp, path)
