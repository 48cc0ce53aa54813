"""Shared helpers of the HDR tests: a procedural radiance map and the error metric."""

from __future__ import annotations

import numpy as np

__all__ = ["scene", "median_rel_error"]


def scene(h: int = 72, w: int = 96, seed: int = 0, dynamic_range: float = 1e4) -> np.ndarray:
    """A smooth, coloured radiance map with flat patches, a ramp and bright spots: (h, w, 3) float64.

    Values span about ``dynamic_range`` (log-uniform-ish), all > 0.
    """
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:h, 0:w] / np.array([h, w])[:, None, None]
    base = np.exp(np.log(dynamic_range) * (0.15 + 0.7 * x) - 4.0)  # horizontal log ramp
    blobs = np.zeros((h, w))
    for _ in range(6):
        cy, cx, r = rng.random(), rng.random(), 0.05 + 0.1 * rng.random()
        blobs += rng.random() * 8 * np.exp(-((y - cy) ** 2 + (x - cx) ** 2) / r**2)
    lum = base * (1.0 + blobs)
    # flat blocks (8x8) so the sampler has flat regions to find
    lum = lum.reshape(h // 8, 8, w // 8, 8).mean(axis=(1, 3)).repeat(8, 0).repeat(8, 1) * (1 + 0.3 * x)
    colour = np.stack([1.0 + 0.3 * np.sin(6 * x), 1.0 + 0.2 * np.cos(5 * y), 1.0 - 0.25 * x * y], axis=-1)
    return lum[..., None] * colour


def median_rel_error(estimate: np.ndarray, truth: np.ndarray) -> float:
    """Median |s·est − truth| / truth after one global scale s per channel (log-median fit)."""
    e = estimate.astype(np.float64)
    s = np.exp(np.median(np.log(truth) - np.log(np.maximum(e, 1e-30)), axis=(0, 1)))
    return float(np.median(np.abs(e * s - truth) / truth))
