"""The caller's image, read in place, and the array layouts the compiled kernels take.

Images are RGB ``uint8`` arrays of shape (H, W, 3), pixel centres at integer coordinates (OpenCV:
u right, v down). RGBA, 16-bit and ``channel_order="bgr"`` are accepted as well.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

ChannelOrder = Literal["rgb", "bgr"]


def contiguous_f64(a: ArrayLike) -> NDArray[np.float64]:
    """``a`` as the C-contiguous float64 array the compiled kernels take."""
    return np.ascontiguousarray(a, dtype=np.float64)


def contiguous_bool(a: ArrayLike) -> NDArray[np.bool_]:
    """``a`` as the C-contiguous bool array the compiled kernels take."""
    return np.ascontiguousarray(a, dtype=np.bool_)


@dataclass(frozen=True, slots=True)
class ImageView:
    """The caller's array, read in place: which channels are R, G, B and how to scale to 8 bit."""

    array: NDArray[Any]
    rgb_index: tuple[int, int, int]
    scale: float  # multiply to get 8-bit values

    @property
    def height(self) -> int:
        return int(self.array.shape[0])

    @property
    def width(self) -> int:
        return int(self.array.shape[1])

    def rgb8(self, array: NDArray[Any]) -> NDArray[Any]:
        """A contiguous RGB uint8 copy of (a crop or subsample of) the array."""
        if array.shape[2] == 3 and self.rgb_index == (0, 1, 2):
            out = array
        elif array.shape[2] == 3 and self.rgb_index == (2, 1, 0):
            out = array[..., ::-1]
        else:
            out = array[..., list(self.rgb_index)]
        if out.dtype != np.uint8:
            out = np.clip(np.rint(out.astype(np.float32) * self.scale), 0, 255).astype(np.uint8)
        return np.ascontiguousarray(out)


def as_view(image: ArrayLike, channel_order: ChannelOrder) -> ImageView:
    """``image`` as a view: the layout checked, copied only where the kernels need it."""
    arr = np.asarray(image)
    if arr.ndim == 2 or (arr.ndim == 3 and arr.shape[2] == 1):
        raise ValueError(
            "colour image needed (H, W, 3) RGB, (H, W, 4) RGBA or BGR; got a greyscale image of "
            f"shape {arr.shape}"
        )
    if arr.ndim != 3 or arr.shape[2] not in (3, 4):
        raise ValueError(f"image must have shape (H, W, 3) or (H, W, 4), got {arr.shape}")
    if arr.shape[0] < 3 or arr.shape[1] < 3:
        raise ValueError(f"image is too small: {arr.shape}")
    if arr.dtype == np.uint8:
        scale = 1.0
    elif arr.dtype == np.uint16:
        scale = 255.0 / 65535.0
    else:
        raise ValueError(f"image dtype must be uint8 or uint16, got {arr.dtype}")
    if channel_order == "rgb":
        idx = (0, 1, 2)
    elif channel_order == "bgr":
        idx = (2, 1, 0)
    else:
        raise ValueError(f"channel_order must be 'rgb' or 'bgr', got {channel_order!r}")
    # The compiled kernels take one array type per dtype: C-contiguous, aligned and writeable
    # (numba types a read-only or strided array differently and would compile it anew, ~10 s).
    # Such frames (np.asarray of a PIL image, a crop, a channel-reversed view) are copied.
    arr = np.require(arr, requirements=("C", "A", "W"))
    return ImageView(arr, idx, scale)
