"""Procedural textures as numpy images: wood grain, cloth, brushed metal, print and seeds.

Each function returns an (H, W, 3) uint8 image, the same for the same arguments (the noise
comes from a fixed seed), so a scene renders the same in every process. Images are shades of
grey or of the colour passed in; row 0 is the texture's v = 0 edge, column 0 its u = 0 edge.
"""

from __future__ import annotations

import cv2
import numpy as np

__all__ = [
    "brushed_metal",
    "cloth",
    "noise",
    "printed_band",
    "seeded",
    "tinted",
    "wood_grain",
]


def noise(shape: tuple[int, int], *, scale: float, seed: int) -> np.ndarray:
    """Smooth value noise in [0, 1] of ``shape`` (H, W) with features about ``scale`` pixels wide (tiles)."""
    rng = np.random.default_rng(seed)
    h, w = shape
    coarse = rng.uniform(size=(max(2, int(round(h / scale))), max(2, int(round(w / scale)))))
    tiled = np.tile(coarse, (3, 3))  # resized with its neighbours, the middle tile wraps seamlessly
    big = cv2.resize(tiled, (3 * w, 3 * h), interpolation=cv2.INTER_CUBIC)[h : 2 * h, w : 2 * w]
    lo, hi = float(big.min()), float(big.max())
    return (big - lo) / max(hi - lo, 1e-9)


def tinted(grey: np.ndarray, rgb: tuple[float, ...]) -> np.ndarray:
    """(H, W, 3) uint8: a grey image in [0, 1] multiplied by the colour ``rgb`` (components in [0, 1])."""
    out = np.clip(grey[..., None] * np.asarray(rgb[:3])[None, None] * 255.0, 0, 255)
    return out.astype(np.uint8)


def wood_grain(size: int = 512, *, rgb: tuple[float, ...] = (0.92, 0.76, 0.56)) -> np.ndarray:
    """Planks of light wood along u: growth rings bent by noise, fine streaks, and plank joints."""
    v, u = np.mgrid[0:size, 0:size] / size
    bend = noise((size, size), scale=size / 3, seed=11)
    rings = 0.5 + 0.5 * np.sin(2.0 * np.pi * (14.0 * v + 2.5 * bend + u))  # whole periods: it tiles
    streaks = np.tile(noise((size, size // 16), scale=2.0, seed=12), (1, 3))  # stretched with its neighbours:
    streaks = cv2.resize(streaks, (3 * size, size), interpolation=cv2.INTER_LINEAR)[:, size : 2 * size]  # it tiles
    grey = 0.80 + 0.12 * rings**3 - 0.08 * streaks
    plank = (np.floor(v * 4) % 2) * 0.04  # four planks of slightly different shade
    grey = grey - plank
    joints = (np.abs((v * 4) % 1.0) < 0.006) | (np.abs((v * 4) % 1.0) > 0.994)
    grey[joints] *= 0.6
    return tinted(np.clip(grey, 0.0, 1.2), rgb)


def cloth(size: int = 256, *, rgb: tuple[float, ...] = (0.55, 0.60, 0.66), threads: int = 64) -> np.ndarray:
    """A plain weave: warp and weft threads over and under each other, with slub noise."""
    v, u = np.mgrid[0:size, 0:size] / size
    pu, pv = (u * threads) % 1.0, (v * threads) % 1.0
    over = ((np.floor(u * threads) + np.floor(v * threads)) % 2) == 0
    warp = np.sin(np.pi * pu) ** 0.6
    weft = np.sin(np.pi * pv) ** 0.6
    grey = np.where(over, 0.75 + 0.25 * warp, 0.70 + 0.25 * weft)
    grey = grey * (0.92 + 0.08 * noise((size, size), scale=size / 12, seed=21))
    return tinted(grey, rgb)


def brushed_metal(size: int = 256, *, rgb: tuple[float, ...] = (0.8, 0.8, 0.82)) -> np.ndarray:
    """Brushed metal: fine streaks along u, and a faint mottle."""
    lines = np.random.default_rng(31).uniform(size=(size, 1))
    streaks = cv2.GaussianBlur(np.repeat(lines, size, axis=1), (1, 3), 0)
    mottle = noise((size, size), scale=size / 6, seed=32)
    grey = 0.82 + 0.14 * streaks + 0.06 * mottle
    return tinted(grey, rgb)


def printed_band(
    size: int = 256,
    *,
    base: tuple[float, ...],
    ink: tuple[float, ...],
    band: tuple[float, float],
    pattern: str = "stripes",
    speckle: float = 0.04,
) -> np.ndarray:
    """A surface of colour ``base`` with a printed band of ``ink`` between v = ``band``.

    Args:
        size: Image side [px].
        base: The surface's colour.
        ink: The print's colour.
        band: (v0, v1) where the band runs along the profile (0 to 1).
        pattern: ``stripes`` (diagonal stripes), ``dots``, ``waves`` or ``solid``.
        speckle: Amplitude of a glaze's or paper's fine speckle.
    """
    v, u = np.mgrid[0:size, 0:size] / size
    if pattern == "stripes":
        mark = ((u * 12 + v * 3) % 1.0) < 0.5
    elif pattern == "dots":
        mark = (((u * 16) % 1.0 - 0.5) ** 2 + ((v * 8) % 1.0 - 0.5) ** 2) < 0.08
    elif pattern == "waves":
        mark = np.abs(((v * 6 + 0.15 * np.sin(2 * np.pi * u * 6)) % 1.0) - 0.5) < 0.18
    else:
        mark = np.ones_like(u, dtype=bool)
    inside = (v >= band[0]) & (v <= band[1])
    edge = inside & ((np.abs(v - band[0]) < 0.015) | (np.abs(v - band[1]) < 0.015))
    colour = np.where((inside & mark)[..., None], np.asarray(ink[:3]), np.asarray(base[:3]))
    colour = np.where(edge[..., None], np.asarray(ink[:3]) * 0.7, colour)
    grain = 1.0 - speckle + speckle * 2.0 * noise((size, size), scale=2.0, seed=41)
    return np.clip(colour * grain[..., None] * 255.0, 0, 255).astype(np.uint8)


def seeded(
    size: int = 256,
    *,
    rgb: tuple[float, ...],
    seed_rgb: tuple[float, ...],
    rows: int,
    per_row: int,
    radius: float = 0.22,
    pit: float = 0.35,
) -> np.ndarray:
    """Seeds in staggered rows on a skin of colour ``rgb``: a strawberry's achenes, each in a darker pit.

    Args:
        size: Image side [px].
        rgb: The skin's colour.
        seed_rgb: The seeds' colour.
        rows: Rows of seeds along v.
        per_row: Seeds round each row (along u).
        radius: A seed's radius, as a fraction of the spacing of the rows.
        pit: How much darker its pit's ring is.
    """
    v, u = np.mgrid[0:size, 0:size] / size
    row = np.floor(v * rows)
    cu = (u * per_row + 0.5 * (row % 2)) % 1.0 - 0.5
    cv = (v * rows) % 1.0 - 0.5
    d = np.hypot(cu * per_row / rows * 0.5, cv)  # the spacing round is about twice the spacing along
    shade = 1.0 - pit * np.clip(1.0 - np.abs(d - 1.6 * radius) / (0.8 * radius), 0.0, 1.0)
    skin = np.asarray(rgb[:3])[None, None] * (shade * (0.9 + 0.1 * noise((size, size), scale=8, seed=51)))[..., None]
    seed = d < radius
    img = np.where(seed[..., None], np.asarray(seed_rgb[:3])[None, None], skin)
    return np.clip(img * 255.0, 0, 255).astype(np.uint8)
