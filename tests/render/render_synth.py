"""Small synthetic meshes and images for the render tests (import as `render_synth`)."""

from __future__ import annotations

import numpy as np


def grid_mesh(n: int = 12):
    """An n x n vertex grid: UVs on [0.05, 0.95]^2, triangles with one winding."""
    u, v = np.meshgrid(np.linspace(0.05, 0.95, n), np.linspace(0.05, 0.95, n))
    uv = np.column_stack([u.ravel(), v.ravel()]).astype(np.float32)
    tris = []
    for i in range(n - 1):
        for j in range(n - 1):
            a = i * n + j
            tris += [[a, a + 1, a + n], [a + 1, a + n + 1, a + n]]
    return uv, np.array(tris, dtype=np.int32)


def smooth_image(h: int, w: int, seed: int = 0) -> np.ndarray:
    """A smooth colourful uint8 image (sums of low-frequency sinusoids)."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    img = np.zeros((h, w, 3))
    for c in range(3):
        for _ in range(3):
            fx, fy = rng.uniform(-0.08, 0.08, 2)
            img[..., c] += np.sin(fx * xx + fy * yy + rng.uniform(0, 6.28))
    img = (img - img.min()) / (img.max() - img.min())
    return np.round(30 + 195 * img).astype(np.uint8)


