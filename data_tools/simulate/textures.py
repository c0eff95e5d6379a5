"""Procedural images the camera samples from: the soil tile, the sky, the tree line, sensor noise."""

from __future__ import annotations

import cv2
import numpy as np

from .world import ROW_SPACING_M, FieldParams

TEXEL_M = 0.01  # ground texture resolution
TILE_LENGTH_M = 6.0  # the soil tile repeats along the row every 6 m
TILE_WIDTH_M = 2 * ROW_SPACING_M  # and across the rows every two rows


def periodic_noise(rng: np.random.Generator, shape: tuple[int, int], scale_px: float) -> np.ndarray:
    """Tileable smooth noise with unit standard deviation (white noise filtered in Fourier space)."""
    white = rng.normal(0.0, 1.0, shape)
    fy = np.fft.fftfreq(shape[0])[:, None]
    fx = np.fft.fftfreq(shape[1])[None, :]
    gain = np.exp(-((fx**2 + fy**2) * (np.pi * scale_px) ** 2))
    smooth = np.real(np.fft.ifft2(np.fft.fft2(white) * gain))
    return smooth / (smooth.std() + 1e-9)


def soil_tile(field: FieldParams, rng: np.random.Generator) -> np.ndarray:
    """The lane floor (BGR uint8), rows at y = +-0.38 m; x along axis 1, y along axis 0.

    Row 0 of the tile is y = -0.76 m (a row line lies at the tile's quarter and three-quarter
    heights). The light under the canopy is baked in as dappled sun flecks.
    """
    h, w = int(round(TILE_WIDTH_M / TEXEL_M)), int(round(TILE_LENGTH_M / TEXEL_M))
    y = (np.arange(h) + 0.5) * TEXEL_M - ROW_SPACING_M
    lateral = (np.abs(y) - ROW_SPACING_M / 2)[:, None]  # signed distance to the nearest row line
    clods = periodic_noise(rng, (h, w), 6) * 0.10 + periodic_noise(rng, (h, w), 1.5) * 0.10
    moisture = periodic_noise(rng, (h, w), 40) * 0.10
    tracks = 0.08 * np.exp(-(((np.abs(y) - 0.17) / 0.05) ** 2))[:, None]  # compacted wheel tracks
    ridge = 0.10 * np.exp(-((lateral / 0.07) ** 2))  # darker, rougher soil along the rows
    brightness = 1.0 + clods + moisture + tracks - ridge
    flecks = _sun_flecks(field, rng, (h, w))
    soil = np.array(field.soil_bgr, np.float32)[None, None, :] * (brightness * flecks)[..., None]
    tile = np.clip(soil, 0, 255).astype(np.uint8)
    _scatter_residue(tile, field, rng)
    _scatter_weeds(tile, field, rng, lateral[:, 0])
    return tile


def _sun_flecks(field: FieldParams, rng, shape) -> np.ndarray:
    """Light on the lane floor: mostly canopy shade, with patches of direct sun."""
    open_sky = np.clip(np.sin(field.sun_elevation_rad) * 1.2, 0.3, 1.0) * (1.0 - 0.5 * field.cloudiness)
    pattern = periodic_noise(rng, shape, 8)
    sunlit = 1.0 / (1.0 + np.exp(-(pattern - 0.8) * 4.0))
    return 0.75 + 0.55 * open_sky * sunlit


def _scatter_residue(tile: np.ndarray, field: FieldParams, rng) -> None:
    """Old stalk pieces and leaves on the ground: short light sticks."""
    h, w = tile.shape[:2]
    count = int(field.residue_density * 900)
    x0, y0 = rng.uniform(0, w, count), rng.uniform(0, h, count)
    angle, length = rng.uniform(0, np.pi, count), rng.uniform(3, 14, count)
    shade = rng.uniform(0.8, 1.3, count)
    for i in range(count):
        colour = tuple(int(min(255, c * shade[i])) for c in (120, 160, 185))
        p0 = (int(x0[i]), int(y0[i]))
        p1 = (int(x0[i] + length[i] * np.cos(angle[i])), int(y0[i] + length[i] * np.sin(angle[i])))
        cv2.line(tile, p0, p1, colour, 1, cv2.LINE_AA)


def _scatter_weeds(tile: np.ndarray, field: FieldParams, rng, lateral: np.ndarray) -> None:
    """Small flat weeds, mostly near the rows."""
    h, w = tile.shape[:2]
    count = int(field.weed_cover * 500)
    rows = rng.integers(0, h, count * 3)
    keep = rng.random(len(rows)) < np.exp(-((lateral[rows] / 0.15) ** 2)) + 0.1
    rows = rows[keep][:count]
    for y in rows:
        x = int(rng.integers(0, w))
        radius = int(rng.integers(1, 5))
        green = (int(rng.integers(30, 70)), int(rng.integers(100, 160)), int(rng.integers(50, 100)))
        cv2.circle(tile, (x, int(y)), radius, green, -1, cv2.LINE_AA)


def sky_image(field: FieldParams, rng: np.random.Generator, size: tuple[int, int]) -> np.ndarray:
    """A vertical gradient from hazy horizon to blue zenith, greyer with clouds (BGR float32)."""
    width, height = size
    t = np.linspace(0.0, 1.0, height, dtype=np.float32)[:, None, None]  # 0 at the top
    zenith = np.array([225, 170, 110], np.float32)
    horizon = np.array([245, 235, 225], np.float32)
    grey = np.array([215, 210, 205], np.float32)
    sky = zenith * (1 - t) + horizon * t
    sky = sky * (1 - 0.7 * field.cloudiness) + grey * 0.7 * field.cloudiness
    clouds = periodic_noise(rng, (height, width), 14)[..., None]
    sky = sky + 18.0 * field.cloudiness * clouds
    return np.broadcast_to(sky, (height, width, 3)).astype(np.float32)


def tree_line(rng: np.random.Generator, width: int) -> np.ndarray:
    """Heights (pixels at 30 m) of the far field edge along the horizon, one per column."""
    return 6.0 + 5.0 * np.abs(periodic_noise(rng, (1, width), 6)[0])


def noise_bank(rng: np.random.Generator, shape: tuple[int, int], sigma: float):
    """Positive and negative parts of a sensor-noise image, to add and subtract with saturation."""
    noise = rng.normal(0.0, sigma, shape + (3,))
    return np.clip(noise, 0, 255).astype(np.uint8), np.clip(-noise, 0, 255).astype(np.uint8)
