"""From a :class:`~uwlpd.synth.render.View` to what each sensor would output.

Color: sRGB uint8, liquid nearly invisible (the background seen through it, slightly displaced
and tinted). Depth: uint16 millimetres, registered to color, 0 = no reading (the stream, shadows
at depth edges, random dropouts, beyond range). Thermal: uint16 centikelvin
(``°C = counts * 0.01 - 273.15``), blurred like LWIR optics, with temporal and column noise.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from uwlpd.synth.render import StaticLayer, View
from uwlpd.synth.scene import FIRST_DYNAMIC, N_OBJ, Obj, Scene, State

F32 = NDArray[np.float32]
U8 = NDArray[np.uint8]
U16 = NDArray[np.uint16]

KELVIN_OFFSET_C = 273.15
COUNTS_PER_K = 100.0
DEPTH_MAX_MM = 4500
LIQUID_TINT = np.array([-6.0, 2.0, 10.0], dtype=np.float32)
STREAM_C = 56.0
POOL_C = 52.0
LID_C = 47.0


def celsius_to_counts(temp_c: F32) -> U16:
    """Temperatures (°C) → uint16 centikelvin counts."""
    counts: U16 = np.clip(np.rint((temp_c + KELVIN_OFFSET_C) * COUNTS_PER_K), 0, 65535).astype(np.uint16)
    return counts


def counts_to_celsius(counts: NDArray[np.uint16]) -> F32:
    """uint16 centikelvin counts → °C (float32)."""
    return (counts.astype(np.float32) / COUNTS_PER_K - KELVIN_OFFSET_C).astype(np.float32)


@dataclass(frozen=True)
class NoiseBank:
    """Precomputed noise frames, reused with a per-frame roll so noise costs one add per frame.

    Attributes:
        frames: (K, H, W[, C]) float32 unit-variance noise, or int16 for color.
    """

    frames: NDArray[np.generic]

    @classmethod
    def make(
        cls, rng: np.random.Generator, shape: tuple[int, ...], count: int = 3, dtype: type = np.float32
    ) -> NoiseBank:
        """``count`` frames of standard normal noise of ``shape``."""
        return cls(rng.standard_normal((count, *shape)).astype(dtype))

    def get(self, index: int) -> NDArray[np.generic]:
        """The noise frame for frame ``index`` (deterministic)."""
        base = self.frames[index % len(self.frames)]
        return np.roll(base, shift=(index * 97) % base.shape[0], axis=0)


def color_lut(scene: Scene) -> F32:
    """(N_OBJ, 3) float32 base colors of the moving objects."""
    lut = np.zeros((N_OBJ, 3), np.float32)
    lut[Obj.TARGET_OUT] = scene.target.rgb
    lut[Obj.TARGET_IN] = np.array(scene.target.rgb) * 0.9
    lut[Obj.SOURCE] = scene.source_rgb
    lut[Obj.LID] = np.array(scene.source_rgb) * 0.8 + 30
    lut[Obj.PERSON] = scene.person_rgb
    lut[Obj.SKIN] = (215, 170, 140)
    lut[Obj.SLEEVE] = (60, 70, 110)
    return lut


def temperature_lut(scene: Scene, state: State) -> F32:
    """(N_OBJ,) float32 surface temperatures of the moving objects at ``state``, °C."""
    lut = np.full(N_OBJ, 22.0, np.float32)
    fill = min(max(state.level_m - scene.target.floor_m, 0.0) / scene.target.height_m, 1.0)
    lut[Obj.TARGET_OUT] = 22.5 + 4.0 * fill
    lut[Obj.TARGET_IN] = 23.0 + 9.0 * fill
    lut[Obj.SOURCE] = 24.0
    lut[Obj.LID] = LID_C if scene.phenomena.lid else 25.0
    lut[Obj.PERSON] = 29.5
    lut[Obj.SKIN] = 33.5
    lut[Obj.SLEEVE] = 28.5
    lut[Obj.POOL] = POOL_C - 3.0 * state.t_s / max(scene.duration_s, 1e-6)
    lut[Obj.STREAM] = STREAM_C
    return lut


def color_image(
    view: View,
    static: StaticLayer,
    lut: F32,
    noise: NDArray[np.generic] | None,
    refraction_px: float = 4.0,
    glint: float = 28.0,
) -> U8:
    """(H, W, 3) uint8 RGB image of ``view``.

    Args:
        view: render from the color camera.
        static: its static layer.
        lut: (N_OBJ, 3) base colors.
        noise: (H, W, 3) int16 noise to add, or ``None``.
        refraction_px: largest sideways displacement of what is seen through the stream, px.
        glint: brightness added on the stream's highlight band (reflectivity), 0-255.
    """
    rgb = static.rgb.copy()
    dyn = view.obj >= FIRST_DYNAMIC
    rgb[dyn] = np.clip(lut[view.obj[dyn]] * view.shade[dyn, None], 0, 255).astype(np.uint8)
    ys, xs = np.nonzero(view.visible_liquid)
    if ys.size:
        h, w = view.t.shape
        stream = view.liquid_obj[ys, xs] == Obj.STREAM
        off = view.offset[ys, xs]
        dx = np.where(stream, np.rint(refraction_px * off), 0).astype(np.intp)
        dy = np.where(stream, 0, 2).astype(np.intp)
        seen = rgb[np.clip(ys + dy, 0, h - 1), np.clip(xs + dx, 0, w - 1)].astype(np.float32)
        shine = np.where(stream & (off > 0.35) & (off < 0.6), glint, 0.0).astype(np.float32)
        rgb[ys, xs] = np.clip(seen * 0.9 + LIQUID_TINT + shine[:, None], 0, 255).astype(np.uint8)
    if noise is not None:
        rgb = np.clip(rgb.astype(np.int16) + np.asarray(noise, np.int16), 0, 255).astype(np.uint8)
    return rgb


def depth_image(view: View, noise: NDArray[np.generic] | None, dropout: NDArray[np.bool_] | None) -> U16:
    """(H, W) uint16 depth, mm, registered to color; 0 = no reading.

    The falling stream gives no reading; liquid in the target is seen through (the depth of what
    lies behind it). With ``noise`` (H, W) float32 unit noise: z-dependent error, shadows where
    depth jumps and random ``dropout`` pixels.
    """
    depth_mm = view.t * np.float32(1000.0)
    if noise is not None:
        sigma_mm = np.float32(0.8) + np.float32(2.2e-6) * depth_mm * depth_mm
        depth_mm += np.asarray(noise, np.float32) * sigma_mm
    out = np.where(np.isfinite(depth_mm) & (depth_mm < DEPTH_MAX_MM), depth_mm, 0)
    out = np.rint(out).astype(np.uint16)
    out[view.visible_liquid & (view.liquid_obj == Obj.STREAM)] = 0
    if dropout is not None:
        jump = np.abs(np.diff(view.t, axis=1, prepend=view.t[:, :1])) > 0.05
        out[jump | np.roll(jump, 1, axis=1) | dropout] = 0
    return out


def thermal_image(
    view: View, static: StaticLayer, lut: F32, noise: F32 | None, column: F32 | None, blur_px: float
) -> U16:
    """(h, w) uint16 thermal frame, centikelvin.

    Args:
        view: render from the thermal camera.
        static: that camera's static layer.
        lut: (N_OBJ,) surface temperatures, °C.
        noise: (h, w) float32 unit temporal noise, or ``None``.
        column: (w,) float32 fixed column pattern, °C, or ``None``.
        blur_px: Gaussian blur sigma of the optics, px.
    """
    temp = static.temp_c.copy()
    dyn = view.obj >= FIRST_DYNAMIC
    temp[dyn] = lut[view.obj[dyn]] + 0.6 * (view.shade[dyn] - 0.6)
    liquid = view.visible_liquid
    temp[liquid] = lut[view.liquid_obj[liquid]]
    if blur_px > 0:
        temp = np.asarray(cv2.GaussianBlur(temp, (0, 0), blur_px), np.float32)
    if noise is not None:
        temp += np.float32(0.05) * noise
    if column is not None:
        temp += column[None, :]
    return celsius_to_counts(temp)
