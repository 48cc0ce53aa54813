"""Headless (offscreen) rendering through EGL — for ``relightviewer render``, tests and benchmarks.

``moderngl.create_context(standalone=True, backend="egl")`` works on these machines with Mesa
llvmpipe and on GPU machines with the vendor's EGL.  Never create a GLX/window context in the
same process afterwards (shared/DESIGN.md).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterable, Iterator

import numpy as np

from relightviewer.errors import RelightError
from relightviewer.progress import ProgressFn, report, sub_range
from relightviewer.render.camera import OrbitCamera
from relightviewer.render.settings import RenderSettings

__all__ = ["HeadlessGLError", "create_headless_context", "render_offscreen", "render_frames", "frame_camera"]


class HeadlessGLError(RelightError):
    """No offscreen OpenGL 3.3 context could be created (missing EGL/Mesa libraries)."""


def create_headless_context():
    """An EGL standalone moderngl context (GL ≥ 3.3 core) or :class:`HeadlessGLError`."""
    import moderngl

    try:
        return moderngl.create_context(standalone=True, backend="egl", require=330)
    except Exception as exc:  # moderngl/glcontext raise plain Exceptions for missing libraries
        raise HeadlessGLError(
            f"cannot create an offscreen OpenGL context through EGL ({exc}); on Debian/Ubuntu install "
            "libegl1 libegl-mesa0 libgl1 libgl1-mesa-dri"
        ) from exc


def frame_camera(scene, azimuth: float = 30.0, elevation: float = 15.0, distance: float | None = None) -> OrbitCamera:
    """An orbit camera aimed at the scene's focus parts; ``distance`` overrides the framing."""
    cam = OrbitCamera(azimuth=azimuth, elevation=elevation)
    lo, hi = scene.bounds(focus_only=True)
    cam.frame(lo, hi)
    if distance is not None:
        if not distance > 0:
            raise ValueError(f"camera distance must be > 0, got {distance}")
        cam.distance = float(distance)
        cam.min_distance = min(cam.min_distance, cam.distance)
        cam.max_distance = max(cam.max_distance, cam.distance)
        cam.set_home()
    return cam


def render_offscreen(scene, settings: RenderSettings, width: int, height: int, camera: OrbitCamera | None = None,
                     **options) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Render one frame offscreen: ``(ldr (H, W, 3) uint8, hdr (H, W, 3) float32)``.

    ``probe`` (array, path or ProbeSource) lights instead of the scene's probes; ``probe_options``
    go to :meth:`~relightviewer.lighting.session.LightingSession.set_probe`.

    ``auto_exposure``: a function of the linear frame ``(H, W, 3) float32`` returning the
    exposure in stops (or ``None`` to keep ``settings.exposure``), e.g. Reinhard's key value;
    the scene is drawn once and only the tone mapping is run again with the chosen exposure
    (one full-screen pass, see :meth:`~relightviewer.render.renderer.SceneRenderer.render`).
    ``lighting``: called with the view's :class:`~relightviewer.lighting.session.LightingSession`
    once the scene and probe are set (``render --hour``, ``--blend``).
    ``details``: a dict filled with ``"exposure"`` (the exposure used) and ``"lighting"``
    (:attr:`~relightviewer.render.renderer.SceneRenderer.last_lighting`: probes, whether a
    sun and shadows were used).  ``options``: those of :func:`render_frames` (``probe``,
    ``probe_name``, ``progress``, ``auto_exposure``, ``details``, ``lighting`` and the probe's
    options); this is its one-frame case.
    """
    frames = render_frames(scene, settings, width, height, [(camera, None)], **options)
    with contextlib.closing(frames):
        _, ldr, hdr = next(frames)
        for _ in frames:  # runs the generator to its end: the context is released, progress reaches 1
            pass
    return ldr, hdr


def render_frames(
    scene,
    settings: RenderSettings,
    width: int,
    height: int,
    frames: Iterable[tuple[OrbitCamera | None, Callable | None]],
    probe=None,
    probe_name: str = "probe",
    progress: ProgressFn | None = None,
    auto_exposure: Callable[[np.ndarray], float | None] | None = None,
    details: dict | None = None,
    lighting: Callable | None = None,
    count: int | None = None,
    occlusion_levels: int | None = None,
    **probe_options,
) -> Iterator[tuple[int, np.ndarray, np.ndarray]]:
    """Render a sequence of frames in **one** EGL context: yields ``(index, ldr, hdr)`` per frame.

    The scene is uploaded, the probe converted and the occlusion prepared once; each item of
    ``frames`` is ``(camera, light)``: the frame's orbit camera (``None``: :func:`frame_camera`)
    and a function called with the view's
    :class:`~relightviewer.lighting.session.LightingSession` before the frame is drawn (``None``:
    the lighting stays; e.g. ``lambda s: s.set_hour(h)`` for a day-lapse).  ``lighting`` is
    called once, before the first frame (``set_time_of_day``).

    ``auto_exposure`` meters the **first** frame only; the exposure it chooses is kept for the
    whole sequence (a turntable or day-lapse must not flicker, and a day must get brighter
    towards noon); ``details["exposure"]`` holds it.  ``details["lighting"]`` is the first
    frame's :attr:`~relightviewer.render.renderer.SceneRenderer.last_lighting`.  ``count``
    (the number of frames, when ``frames`` has no ``len``) only scales the progress.
    ``occlusion_levels``: the occlusion's refinement near silhouettes (:meth:`SceneView.
    prepare_occlusion`; ``None``: the library's default, none).

    Close the generator (``contextlib.closing``) when not running it to its end: the context is
    released then.
    """
    from relightviewer.render.view import SceneView

    frames = iter(frames) if count is not None else list(frames)
    total = count if count is not None else len(frames)
    report(progress, 0.0, "creating the EGL context")
    ctx = create_headless_context()
    try:
        view = SceneView(ctx)
        renderer = view.renderer
        renderer.hdr_on_demand.enabled = False  # every frame's HDR is read: write it as it is drawn
        try:
            report(progress, 0.05, "uploading the scene")
            view.set_scene(scene)
            if probe is not None:
                report(progress, 0.1, "converting the probe")
                view.lighting.set_probe(probe_name, probe, **probe_options)
                if settings.probe is not None and settings.probe != probe_name:
                    settings = settings.copy(probe=probe_name)
            if lighting is not None:
                lighting(view.lighting)
            if settings.occlusion and scene.parts:
                view.set_occlusion(view.prepare_occlusion(sub_range(progress, 0.15, 0.3), occlusion_levels))
            start = 0.3 if total > 1 else 0.7
            for index, (camera, light) in enumerate(frames):
                if light is not None:
                    light(view.lighting)
                camera = camera or frame_camera(scene)
                what = f"frame {index + 1}/{total}" if total > 1 else f"rendering {width}x{height}"
                report(progress, start + (1.0 - start) * index / max(total, 1), what)
                view.render(camera, settings, width, height)
                hdr = renderer.read_hdr()
                if index == 0 and auto_exposure is not None:
                    chosen = auto_exposure(hdr)
                    if chosen is not None:
                        settings = settings.copy(exposure=float(chosen)).validate()
                        view.render(camera, settings, width, height)  # tone-map pass only
                if index == 0 and details is not None:
                    details["exposure"] = float(settings.exposure)
                    details["lighting"] = dict(renderer.last_lighting)
                yield index, renderer.read_ldr(), hdr
        finally:
            renderer.release()
    finally:
        ctx.release()
    report(progress, 1.0, "done")
