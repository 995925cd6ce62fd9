"""Benchmark: the two depth-map methods the dense stage could use, on one reconstructed run
against the simulator's truth: OpenCV semi-global matching on rectified pairs (what
``io/reconstruct/dense/stereo.py`` does) and a plane sweep with ZNCC (fronto-parallel planes
in inverse depth, 7x7 windows, the same two partners, parabola sub-plane refinement).

Usage::

    python benchmarks/dense_matchers.py RUN_DIR [--quality draft] [--views 0,12,24,36]

RUN_DIR needs ``colmap/sparse/0`` (``orbitscan reconstruct RUN --no-dense``) and ``truth/``.
For each view: the object pixels with a depth, the share within 1 and 2 cm of the true
surface, and the process CPU time of the depth map.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np


def _plane_sweep(views, i, partners, grey, n_planes: int = 160, win: int = 7):
    import cv2

    ref = views[i]
    g0 = grey(ref).astype(np.float32)
    h, w = g0.shape
    zlo, zhi = ref.depth_range_m[0] * 0.85, ref.depth_range_m[1] * 1.15
    inv = np.linspace(1 / zhi, 1 / zlo, n_planes)

    def box(a):
        return cv2.boxFilter(a, -1, (win, win))

    m0 = box(g0)
    s0 = np.sqrt(np.maximum(box(g0 * g0) - m0 * m0, 1e-6))
    kinv = np.linalg.inv(ref.k)
    src = {j: grey(views[j]).astype(np.float32) for j in partners}
    cost = np.zeros((n_planes, h, w), np.float32)
    for ip, q in enumerate(inv):
        for j in partners:
            s = views[j]
            r = s.rotation @ ref.rotation.T
            t = s.translation - r @ ref.translation
            hom = s.k @ (r + np.outer(t, [0.0, 0.0, 1.0]) * q) @ kinv  # plane z = 1 / q
            warped = cv2.warpPerspective(
                src[j], hom, (w, h), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
            )
            m1 = box(warped)
            s1 = np.sqrt(np.maximum(box(warped * warped) - m1 * m1, 1e-6))
            cost[ip] += (box(g0 * warped) - m0 * m1) / (s0 * s1) / len(partners)
    k = np.clip(cost.argmax(axis=0), 1, n_planes - 2)
    yy, xx = np.mgrid[0:h, 0:w]
    c0, c1, c2 = cost[k - 1, yy, xx], cost[k, yy, xx], cost[k + 1, yy, xx]
    den = c0 - 2 * c1 + c2
    off = np.where(den < 0, 0.5 * (c0 - c2) / np.where(den < 0, den, -1.0), 0.0)
    q = inv[k] + np.clip(off, -0.5, 0.5) * (inv[1] - inv[0])
    return np.where(c1 > 0.7, 1.0 / q, 0.0).astype(np.float32)


def main(argv: list[str] | None = None) -> int:
    from orbitscan.io.reconstruct.dense import pipeline as dense
    from orbitscan.io.reconstruct.dense.evaluate import compose_world_to_truth
    from orbitscan.io.reconstruct.dense.filtering import agree_pairs, unproject
    from orbitscan.io.reconstruct.dense.params import dense_params_for
    from orbitscan.io.reconstruct.dense.stereo import pair_depth
    from orbitscan.io.reconstruct.dense.views import georeference, stereo_partners
    from orbitscan.io.reconstruct.inputs import read_positions
    from orbitscan.io.reconstruct.score import distances_to_mesh, load_mesh

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--quality", default="draft")
    ap.add_argument("--views", default="0,12,24,36")
    args = ap.parse_args(argv)
    params = dense_params_for(args.quality)
    run = args.run
    scene = dense._prepare(run, run / "colmap" / "sparse" / "0", run / "colmap" / "dense", params)
    w2t = compose_world_to_truth(
        georeference(scene.rec, read_positions(run, truth=False)).sim,
        georeference(scene.rec, read_positions(run, truth=True)).sim,
    )
    truth = load_mesh(run)
    views = scene.views
    partners = stereo_partners(views, scene.region.centre, params.pair_angles_deg)

    def judge(i: int, depth: np.ndarray) -> tuple[int, float, float]:
        pts = unproject(views[i], dense._mask_region(views[i], depth, scene.region))
        d = distances_to_mesh(w2t.apply(pts), truth) if len(pts) else np.ones(1)
        return len(pts), float(np.mean(d <= 0.01)), float(np.mean(d <= 0.02))

    for i in (int(v) for v in args.views.split(",")):
        c0 = time.process_time()
        maps = [
            pair_depth(views[i], views[j], dense._grey(views[i]), dense._grey(views[j]), params)
            for j in partners[i]
        ]
        sgm = agree_pairs(maps, params.pair_agree_frac)
        c_sgm = time.process_time() - c0
        c0 = time.process_time()
        sweep = _plane_sweep(views, i, partners[i], dense._grey)
        c_sweep = time.process_time() - c0
        for name, depth, cpu in (("sgm", sgm, c_sgm), ("sweep", sweep, c_sweep)):
            n, a1, a2 = judge(i, depth)
            p = f"dense_matchers.view{i}.{name}"
            print(f"{p}.object_pixels: {n}")
            print(f"{p}.within_1cm: {a1:.4f}")
            print(f"{p}.within_2cm: {a2:.4f}")
            print(f"{p}.cpu: {cpu:.3g} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
