"""What a RealSense stereo depth camera makes of the exact depth the renderer sees.

ergoCub's head camera is a RealSense D450 module: the D455's stereo pair (95 mm baseline,
87 deg horizontal depth field of view), streamed at 640 x 480 and aligned to the colour image.
Stereo depth is ``z = f B / d`` for a disparity ``d`` px between the two imagers (focal
length ``f`` px at the stream's width, baseline ``B`` m), and its errors follow from that:

* noise: the disparity is matched to about 0.08 px RMS (Intel's D400 tuning guide), so the
  depth error grows with the square of the distance, ``rms(z) = z^2 * 0.08 / (f B)``: 2.5 mm
  at 1 m, 40 mm (1 %) at 4 m at 640 px, inside the datasheet's 2 % at 4 m;
* quantisation: disparities come in steps of 1/32 px (the depth then rounded to the 1 mm
  unit of the stored frames);
* no data (0, as in the robot's logs): nearer than Min-Z = f B / 126 (the disparity search
  range of 126 px; 0.26 m at 640 px, the datasheet's 0.52 m at 1280 px), beyond the driver's
  10 m far clip, and where one imager cannot see what the other sees: the band to the left of
  a nearer surface, ``f B (1/z_near - 1/z_far)`` px wide, that the right imager's view of the
  far surface is blocked in.

``StereoDepth.apply`` maps an exact depth image (metres, any square size with the camera's
vertical field of view) to the sensor's; ``DEPTH_MODELS`` names the choices ``xbg sim
generate`` and ``xbg eval`` take (``exact``: the renderer's depth unchanged).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from xbg.spec.depth import DEPTH_MODELS


def depth_sensor(name: str) -> StereoDepth | None:
    """The depth model a ``DEPTH_MODELS`` name stands for (None: exact depth)."""
    if name not in DEPTH_MODELS:
        raise ValueError(f"unknown depth model {name!r}; known: {', '.join(DEPTH_MODELS)}")
    return StereoDepth() if name == "realsense" else None


@dataclass(frozen=True, kw_only=True)
class StereoDepth:
    """A stereo depth sensor (defaults: RealSense D450 at 640 x 480, module docstring)."""

    baseline_m: float = 0.095
    stream_width_px: int = 640
    hfov_deg: float = 87.0
    subpixel_rms_px: float = 0.08
    subpixel_step_px: float = 1.0 / 32.0
    disparity_search_px: float = 126.0
    far_clip_m: float = 10.0

    @property
    def focal_px(self) -> float:
        """Focal length in px of the depth stream."""
        return 0.5 * self.stream_width_px / float(np.tan(np.deg2rad(self.hfov_deg) / 2.0))

    @property
    def min_range_m(self) -> float:
        """Min-Z: the distance of the largest disparity searched."""
        return self.focal_px * self.baseline_m / self.disparity_search_px

    def rms_error_m(self, depth_m: np.ndarray | float) -> np.ndarray:
        """Depth noise, m RMS, at ``depth_m``."""
        z = np.asarray(depth_m, np.float64)
        return z**2 * self.subpixel_rms_px / (self.focal_px * self.baseline_m)

    def apply(self, depth_m: np.ndarray, rng: np.random.Generator, *, fovy_deg: float) -> np.ndarray:
        """Exact depth (H, W) m, > 0 -> the sensor's depth (H, W) m, 0 = no data.

        ``fovy_deg``: the image's vertical field of view, which sets its focal length in px
        for the occlusion band (the band is as wide in angle as at the sensor's resolution).
        """
        z = np.asarray(depth_m, np.float64)
        fb = self.focal_px * self.baseline_m
        disparity = fb / np.maximum(z, 1e-6)
        noisy = disparity + rng.normal(0.0, self.subpixel_rms_px, z.shape)
        noisy = np.round(noisy / self.subpixel_step_px) * self.subpixel_step_px
        with np.errstate(divide="ignore"):
            out = np.where(noisy > 0, fb / noisy, 0.0)
        valid = (z >= self.min_range_m) & (z <= self.far_clip_m) & (noisy > 0) & ~self.occluded(z, fovy_deg=fovy_deg)
        return np.where(valid & (out <= self.far_clip_m), out, 0.0)

    def occluded(self, depth_m: np.ndarray, *, fovy_deg: float) -> np.ndarray:
        """(H, W) bool: pixels the right imager cannot see, in an exact depth image ``depth_m``.

        In the right imager, column u appears at ``u - d(u)`` (d: the disparity in image px);
        u is hidden when some column to its right lands at or left of it with a larger
        disparity, i.e. when ``min_{v > u} (v - d(v)) < u - d(u)``.
        """
        z = np.asarray(depth_m, np.float64)
        width = z.shape[-1]
        focal_image_px = 0.5 * z.shape[-2] / float(np.tan(np.deg2rad(fovy_deg) / 2.0))
        shifted = np.arange(width) - focal_image_px * self.baseline_m / np.maximum(z, 1e-6)
        # Running minimum over the columns to the right of each column (inf past the last).
        right_min = np.minimum.accumulate(shifted[..., ::-1], axis=-1)[..., ::-1]
        right_min = np.concatenate([right_min[..., 1:], np.full((*z.shape[:-1], 1), np.inf)], axis=-1)
        return right_min < shifted - 1e-9
