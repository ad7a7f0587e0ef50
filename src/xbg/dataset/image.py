"""Image preprocessing shared by ingestion, the simulator, training windows and the runtime.

The reference resizes the shorter side to 224 with antialiasing and centre-crops to 224x224
(torchvision ``Resize(224)`` + ``CenterCrop(224)``), then clamps depth at 4 m and divides by
4 m. Storage keeps depth in millimetres; ``depth_unit`` does the [0, 1] encoding at load time
so the clamp stays a parameter.
"""

from __future__ import annotations

import numpy as np
from PIL import Image

from xbg.spec.timing import TIMING


def _resized_shape(height: int, width: int, size: int) -> tuple[int, int]:
    """(h, w) after scaling the shorter side to ``size`` (torchvision rounding: int(x))."""
    if height <= width:
        return size, max(size, int(size * width / height))
    return max(size, int(size * height / width)), size


def _centre_crop(img: np.ndarray, size: int) -> np.ndarray:
    h, w = img.shape[:2]
    top = int(round((h - size) / 2.0))
    left = int(round((w - size) / 2.0))
    return img[top : top + size, left : left + size]


def resize_crop_rgb(rgb: np.ndarray, size: int = TIMING.image_size) -> np.ndarray:
    """uint8 (H, W, 3) RGB -> uint8 (size, size, 3): antialiased bilinear resize, centre crop."""
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"expected uint8 (H, W, 3) RGB, got {rgb.dtype} {rgb.shape}")
    h, w = _resized_shape(rgb.shape[0], rgb.shape[1], size)
    if (h, w) != rgb.shape[:2]:
        rgb = np.asarray(Image.fromarray(rgb).resize((w, h), Image.Resampling.BILINEAR))
    return np.ascontiguousarray(_centre_crop(rgb, size))


def resize_crop_depth(depth_mm: np.ndarray, size: int = TIMING.image_size) -> np.ndarray:
    """uint16 (H, W) millimetres -> uint16 (size, size): antialiased bilinear, centre crop.

    Filtering happens on float millimetres, then rounds; 0 (no data) pixels are averaged
    like any other value, as the reference does on its [0, 1] depth.
    """
    if depth_mm.ndim != 2:
        raise ValueError(f"expected (H, W) depth, got shape {depth_mm.shape}")
    h, w = _resized_shape(depth_mm.shape[0], depth_mm.shape[1], size)
    out = depth_mm
    if (h, w) != depth_mm.shape:
        img = Image.fromarray(depth_mm.astype(np.float32), mode="F")
        out = np.asarray(img.resize((w, h), Image.Resampling.BILINEAR))
        out = np.clip(np.rint(out), 0, 65535)
    return np.ascontiguousarray(_centre_crop(out, size).astype(np.uint16))


def depth_m_to_mm(depth_m: np.ndarray) -> np.ndarray:
    """float metres (YARP, MuJoCo) -> uint16 millimetres as the robot logger stores them."""
    mm = np.nan_to_num(np.asarray(depth_m, np.float64) * 1000.0, nan=0.0, posinf=0.0, neginf=0.0)
    return np.clip(np.rint(mm), 0, 65535).astype(np.uint16)


def depth_unit(depth_mm: np.ndarray, clamp_mm: float = TIMING.depth_clamp_mm) -> np.ndarray:
    """uint16 millimetres -> float32 in [0, 1]: clamp at ``clamp_mm``, divide by it."""
    return (np.minimum(np.asarray(depth_mm, np.float32), clamp_mm) / np.float32(clamp_mm)).astype(np.float32)
