"""How a dataset browser is built: sizes and image quality, every default documented here."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from uwlpd.meta.base import StrictModel
from uwlpd.store import layout

WEBP_MAX_PX = 16383
"""Largest side of a WebP image, px."""

SITE_FORMAT = 1
"""Version of the site's page and asset layout; a change rebuilds every trial's assets."""


class SiteParams(StrictModel):
    """Sizes and quality of the pictures of a site (``uwlpd browse``)."""

    tile_width_px: int = Field(
        240, ge=32, le=1280,
        description="Width of each view of the player (color + liquid, depth, thermal), px; the height "
        "follows the color aspect. 240 keeps a 450-frame 640x480 trial's assets under 3 MB.",
    )
    image_format: Literal["webp", "jpeg"] = Field(
        "webp", description="Format of the image strips and thumbnails: WebP (every current browser; about "
        "2.5x smaller than JPEG at the same quality on these frames) or JPEG (any browser).",
    )
    quality: int = Field(
        75, ge=30, le=100, description="Lossy quality of the strips and thumbnails (OpenCV's 0-100 scale).",
    )
    frames_per_strip: int = Field(
        layout.SHARD_FRAMES, ge=1, le=256,
        description="Frames per image strip: one JPEG per storage shard, so a frame is one strip away.",
    )
    thumb_width_px: int = Field(144, ge=32, le=640, description="Width of a trial's thumbnail on the index, px.")
    mask_cover: float = Field(
        0.3, gt=0, le=1,
        description="A reduced pixel shows liquid when at least this fraction of the full-size pixels it "
        "covers are liquid: thin streams stay visible at the reduced size.",
    )
    range_samples: int = Field(
        16, ge=1, description="Frames sampled to fix a trial's depth and thermal colour ranges (one range "
        "per trial, so colours mean the same over the whole player).",
    )

    @model_validator(mode="after")
    def _strip_fits(self) -> SiteParams:
        if self.image_format == "webp" and self.frames_per_strip * self.tile_width_px > WEBP_MAX_PX:
            # rows are at most as tall as wide for the 4:3 and 16:9 cameras here; checked again per trial
            raise ValueError(f"frames_per_strip * tile_width_px must be at most {WEBP_MAX_PX} for WebP strips "
                             "(use a smaller tile width, or --image-format jpeg)")
        return self

    @property
    def suffix(self) -> str:
        """File suffix of the pictures: ``.webp`` or ``.jpg``."""
        return ".webp" if self.image_format == "webp" else ".jpg"
