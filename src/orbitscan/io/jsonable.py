"""Plain JSON values from what the program holds: dataclasses, numpy values, paths, tuples.

Non-finite floats become ``null`` (JSON has no NaN), so every file and every ``--json`` output
parses with any JSON reader.
"""

from __future__ import annotations

import math
from dataclasses import asdict, is_dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["to_jsonable"]


def to_jsonable(obj: Any) -> Any:
    """Dataclasses, numpy values, paths and tuples to plain JSON types; NaN and inf to None.

    >>> to_jsonable({"a": (np.float64(1.5), float("nan")), 2: Path("x")})
    {'a': [1.5, None], '2': 'x'}
    """
    if is_dataclass(obj) and not isinstance(obj, type):
        return to_jsonable(asdict(obj))
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return to_jsonable(obj.item())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, Path):
        return str(obj)
    return obj
