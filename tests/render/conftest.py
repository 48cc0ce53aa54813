"""Fixtures for the view tests: one EGL context per session (skips cleanly without EGL)."""

from __future__ import annotations

import numpy as np
import pytest

from relightviewer.probe.layouts import latlong_directions


@pytest.fixture(scope="session")
def gl_ctx():
    try:
        from relightviewer.render.headless import create_headless_context

        ctx = create_headless_context()
    except Exception as exc:  # any failure to get EGL means: skip, not fail
        pytest.skip(f"no EGL OpenGL context: {exc}")
    yield ctx
    ctx.release()


@pytest.fixture
def view(gl_ctx):
    """A :class:`~relightviewer.render.view.SceneView` (renderer + lighting session, plain SH)."""
    from relightviewer.render.view import SceneView

    v = SceneView(gl_ctx, sh_window=None)
    yield v
    v.release()


def smooth_radiance(d: np.ndarray) -> np.ndarray:
    """A smooth, strictly positive, coloured radiance function of direction (degree ≤ 2)."""
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    r = 1.0 + 0.6 * x + 0.3 * y + 0.4 * z * z
    g = 1.2 - 0.5 * z + 0.2 * x * y
    b = 0.8 + 0.5 * y + 0.3 * x * z
    return np.stack([r, g, b], axis=-1)


@pytest.fixture(scope="session")
def smooth_fn():
    """:func:`smooth_radiance` as a fixture (test modules must not ``import conftest``: the name
    is shared by every conftest.py of the suite)."""
    return smooth_radiance


@pytest.fixture(scope="session")
def smooth_probe() -> np.ndarray:
    """``(128, 256, 3) float32`` lat-long of :func:`smooth_radiance`."""
    return smooth_radiance(latlong_directions(128)).astype(np.float32)


@pytest.fixture
def view_pair(gl_ctx, smooth_probe):
    """``make(scene_fn, configure)``: two :class:`~relightviewer.render.view.SceneView` of
    ``scene_fn()`` lit by :func:`smooth_radiance`, ``configure(renderer, first)`` applied to each
    (A/B tests of one renderer option); released after the test."""
    from relightviewer.render.view import SceneView

    views = []

    def make(scene_fn, configure):
        for first in (True, False):
            v = SceneView(gl_ctx, scene_fn(), sh_window=None)
            v.lighting.set_probe("smooth", smooth_probe)
            configure(v.renderer, first)
            views.append(v)
        return views

    yield make
    for v in views:
        v.release()
