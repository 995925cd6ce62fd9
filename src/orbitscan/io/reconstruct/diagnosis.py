"""What went wrong with a reconstruction, in words: which images each model holds, which are
missing from the main one, and what to try."""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

__all__ = ["Registration", "diagnose_registration", "name_ranges", "no_model_advice"]


def name_ranges(subset: list[str]) -> list[str]:
    """Consecutive image names (by their number) joined as ranges, in capture order.

    >>> name_ranges(["IMG_0001.jpg", "IMG_0002.jpg", "IMG_0003.jpg", "IMG_0007.jpg"])
    ['IMG_0001.jpg-IMG_0003.jpg', 'IMG_0007.jpg']
    """

    def number(name: str) -> int | None:
        m = re.search(r"(\d+)\D*$", name)
        return int(m.group(1)) if m else None

    out: list[str] = []
    run: list[str] = []
    for name in subset:
        prev = number(run[-1]) if run else None
        here = number(name)
        if run and (prev is None or here is None or here != prev + 1):
            out.append(run[0] if len(run) == 1 else f"{run[0]}-{run[-1]}")
            run = []
        run.append(name)
    if run:
        out.append(run[0] if len(run) == 1 else f"{run[0]}-{run[-1]}")
    return out


def no_model_advice(n_images: int) -> tuple[list[str], list[str]]:
    """Problems and suggestions when COLMAP made no model at all."""
    problems = [f"no model: COLMAP could not initialise from any of the {n_images} images"]
    suggestions = [
        "check that consecutive images overlap by >= 60% and show texture",
        "try --matcher exhaustive and full --max-image-size",
    ]
    return problems, suggestions


@dataclass(frozen=True, kw_only=True, slots=True)
class Registration:
    """Which images went where: the main model's image names, the images not in it, each
    model's images as name ranges (largest model first), and what that means for the user."""

    registered: set[str]
    unregistered: list[str]
    model_images: list[list[str]]
    problems: list[str]
    suggestions: list[str]


def diagnose_registration(names: list[str], ordered: list[tuple[int, Any]]) -> Registration:
    """Registration of ``names`` (capture order) in the models ``ordered`` as (index,
    ``pycolmap.Reconstruction``) pairs, largest first: the first is the main model."""
    problems: list[str] = []
    suggestions: list[str] = []
    best_idx, rec = ordered[0]
    reg_names = {rec.image(i).name for i in rec.reg_image_ids()}
    unregistered = [n for n in names if n not in reg_names]
    in_model = {k: {rec_k.image(i).name for i in rec_k.reg_image_ids()} for k, rec_k in ordered}
    model_images = [name_ranges([n for n in names if n in in_model[k]]) for k, _ in ordered]
    if len(ordered) > 1:
        groups = "; ".join(
            f"sparse/{k}{' (main)' if k == best_idx else ''}: {', '.join(r)} "
            f"({len(in_model[k])} images)"
            for (k, _), r in zip(ordered, model_images, strict=True)
        )
        problems.append(
            f"the orbit split into {len(ordered)} separate models ({groups}); the models do "
            f"not share a frame, so the figures below are for the largest, sparse/{best_idx}"
        )
        suggestions.append(
            "the gaps between those groups had too little overlap or too many blurred images: "
            "fly that part again with more photos per round (smaller step), slower, or with a "
            "shorter exposure; or rerun with --matcher exhaustive to look for links between the "
            "groups"
        )
    if unregistered:
        nowhere = [n for n in unregistered if not any(n in v for v in in_model.values())]
        problems.append(
            f"{len(unregistered)} of {len(names)} images not in the main model: "
            + ", ".join(name_ranges(unregistered))
            + (f" ({len(nowhere)} of them in no model at all)" if nowhere else "")
        )
        suggestions.append(
            "look at those images for blur, over/under exposure or too little overlap with their "
            "neighbours; fly slower or shoot more often there"
        )
    return Registration(
        registered=reg_names,
        unregistered=unregistered,
        model_images=model_images,
        problems=problems,
        suggestions=suggestions,
    )
