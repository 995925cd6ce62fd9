"""The report's interactive 3D view of the model: the viewer script and the model's bytes next to
the mesh (``model/viewer.js``, ``model/mesh_glb.js``), and the HTML that shows them. No
library, no network: the script is this package's own ``viewer.js``."""

from __future__ import annotations

import base64
import html
import json
import math
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from orbitscan.io.atomic import write_text_atomic
from orbitscan.io.reconstruct.dense.export import GLTF_FROM_WORLD

__all__ = ["model_section_html", "write_viewer_files"]


def write_viewer_files(model_dir: Path) -> dict[str, str]:
    """``viewer.js`` and ``mesh_glb.js`` (the .glb as base64, for pages opened from a file,
    where browsers refuse to fetch) beside ``mesh.glb``; their paths relative to the run."""
    script = resources.files("orbitscan.io.reconstruct.dense").joinpath("viewer.js").read_text()
    write_text_atomic(model_dir / "viewer.js", script)
    data = base64.b64encode((model_dir / "mesh.glb").read_bytes()).decode("ascii")
    write_text_atomic(model_dir / "mesh_glb.js", f'window.ORBITSCAN_GLB_B64 = "{data}";\n')
    return {"viewer": "model/viewer.js", "viewer_data": "model/mesh_glb.js"}


def _fmt(v: Any, spec: str, unit: str = "") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    return f"{v:{spec}}{unit}"


def _rows(d: dict[str, Any]) -> list[tuple[str, str]]:
    size = d.get("image_size_px") or []
    rows = [
        (
            "Depth maps",
            f"{d.get('backend', '—')}; {d.get('views', 0)} views"
            + (f" at {size[0]}x{size[1]} px" if len(size) == 2 else "")
            + f", {d.get('pairs', 0)} pairs",
        ),
        (
            "Scale and up",
            f"{d.get('scale_source', '—')}; fit residual "
            f"{_fmt(d.get('scale_residual_rmse_m'), '.3f', ' m')}, scale ± {_fmt(d.get('scale_std_pct'), '.3f', ' %')}"
            + (
                f", error against the truth {_fmt(d.get('scale_error_pct'), '+.3f', ' %')}"
                if d.get("scale_error_pct") is not None
                else ""
            ),
        ),
        (
            "Mesh",
            f"{d.get('faces', 0)} triangles, {d.get('vertices', 0)} vertices (voxel {1000 * d.get('voxel_m', 0):.0f} mm; "
            f"cut: {d.get('faces_cut_ground_or_outside', 0)} ground/outside, {d.get('faces_cut_floating', 0)} floating)",
        ),
        ("Dense points", str(d.get("points", 0))),
        (
            "Wall time",
            f"{d.get('wall_s', 0):.1f} s ("
            + ", ".join(f"{k} {v:.1f} s" for k, v in d.get("stage_wall_s", {}).items())
            + ")",
        ),
        (
            "CPU time",
            f"{d.get('cpu_s', 0):.1f} s ("
            + ", ".join(f"{k} {v:.1f} s" for k, v in d.get("stage_cpu_s", {}).items())
            + ")",
        ),
    ]
    t = d.get("truth") or {}
    if "accuracy_1cm" in t:
        rows.append(
            (
                "Against the truth",
                f"accuracy {100 * t['accuracy_1cm']:.1f} % within 1 cm ({100 * t.get('accuracy_2cm', 0):.1f} % within 2 cm), "
                f"completeness {100 * t.get('completeness_1cm', 0):.1f} % ({100 * t.get('completeness_2cm', 0):.1f} %), "
                f"F-score {t.get('fscore_1cm', 0):.3f} ({t.get('fscore_2cm', 0):.3f})",
            )
        )
    return rows


def model_section_html(dense: dict[str, Any]) -> str:
    """The model part of the reconstruction section: verdict, figures and, when a mesh was
    made, the 3D view (links relative to the run folder)."""
    ok = dense.get("failed_stage") is None and dense.get("faces", 0) > 0
    verdict = "made" if ok else f"not made (stage: {dense.get('failed_stage')})"
    body = "\n".join(
        f"    <tr><th>{html.escape(k)}</th><td>{html.escape(v)}</td></tr>" for k, v in _rows(dense)
    )
    parts = [
        '  <div id="model">',
        f"  <h3>3D model: {html.escape(verdict)}</h3>",
        f'  <table class="metrics">\n{body}\n  </table>',
    ]
    problems = "".join(f"\n    <li>{html.escape(p)}</li>" for p in dense.get("problems", []))
    if problems:
        parts.append(f'  <ul class="problems">{problems}\n  </ul>')
    out = dense.get("outputs", {})
    if ok and "viewer" in out:
        cams = np.asarray(dense.get("camera_centres_m") or np.zeros((0, 3)), float).reshape(-1, 3)
        cams_gltf = json.dumps(np.round(cams @ GLTF_FROM_WORLD.T, 3).tolist())
        parts += [
            f'  <canvas id="orbitscan-model" width="900" height="600" style="width:900px;max-width:100%;height:600px;'
            f'border:1px solid #ccc" data-glb="{html.escape(out["glb"])}" data-cameras="{html.escape(cams_gltf)}"></canvas>',
            '  <p id="orbitscan-model-note">Drag to orbit, wheel to zoom, double-click to reset; '
            "orange: the camera positions on their ring.</p>",
            f'  <script src="{html.escape(out["viewer_data"])}"></script>',
            f'  <script src="{html.escape(out["viewer"])}"></script>',
        ]
    files = ", ".join(f'<a href="{html.escape(v)}">{html.escape(k)}</a>' for k, v in out.items())
    parts += [f"  <p>Model files: {files}</p>", "  </div>"]
    return "\n".join(parts)
