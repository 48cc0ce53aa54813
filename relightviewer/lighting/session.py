"""The lighting session: the one place that knows what a frame is lit with (GL-free).

A :class:`LightingSession` owns

* the **probe set**: every probe given to it (a file opened, a tool's result, the scene's own
  probes, loaded on first use) as a float32 cube map with the SH coefficients of its
  irradiance, each under a name and a version (bumped when a probe is replaced under its name);
* the **mode**: one probe, a blend of two probes (:data:`BLEND`), or a time of day
  (:data:`TIME_OF_DAY`: a day of probes interpolated with one moving sun);
* the **sun splits** (sun shadows): per whole probe, unknown / no sun / its sun-free remainder
  and the sun as a directional light, tied to the probe's version so a late split of a replaced
  probe is dropped.

and :meth:`LightingSession.resolve` turns the current choice into one immutable
:class:`FrameLighting` — the environment cube(s) and blend weight, the diffuse representation
(order-2 SH irradiance, ``(9, 3) float32``), the directional sun and whether it casts shadows.
The renderer (:class:`relightviewer.render.renderer.SceneRenderer`) only uploads the cube arrays
of the :class:`Environment` objects it is handed and draws; the GUI and the command line only
call the session.  Nothing here imports GL.

The CPU work of loading (reading, resampling to a cube, projecting to SH, splitting the sun)
is done by the ``prepare_*`` methods, which read nothing but their arguments and the session's
fixed options, so a GUI worker thread can run them; the matching ``add_*`` / ``set_*`` methods
apply the result on the main thread and are cheap.

Example
-------
>>> import numpy as np
>>> session = LightingSession()
>>> _ = session.set_probe("grey", np.full((8, 16, 3), 0.5, np.float32))
>>> light = session.resolve()
>>> light.name, light.environment.cube.shape
('grey', (6, 8, 8, 3))
>>> round(float(light.irradiance_sh[0, 0]) * 0.282095, 4)  # E = π · 0.5 everywhere
1.5708
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from relightviewer.diffuse.sun import SunInfo
from relightviewer.errors import InputError
from relightviewer.lighting.probes import (
    SH_WINDOW,
    default_cube_size,
    diffuse_map_sh,
    guess_layout,
    probe_irradiance_sh,
    probe_to_cube,
    probe_to_latlong,
    split_probe_sun,
)
from relightviewer.progress import ProgressFn, report, sub_range

__all__ = [
    "LightingSession",
    "FrameLighting",
    "Environment",
    "PreparedProbe",
    "PreparedSunSplit",
    "PreparedDay",
    "BLEND",
    "TIME_OF_DAY",
    "NEUTRAL",
    "MAX_GLOSSY_LEVELS",
    "IRRADIANCE_CUBE_SIZE",
    "SH_TOLERANCE",
    "diffuse_of",
]

#: Names of the derived lightings in the probe switch: the two-probe blend and the time of day.
BLEND = "blend"
TIME_OF_DAY = "time of day"
#: A constant grey probe that lights frames before any probe is given (never listed).
NEUTRAL = "neutral"

#: Prefiltered glossy levels a probe may carry.
MAX_GLOSSY_LEVELS = 16

#: Face size of the exactly computed irradiance cube maps (E is smooth once the sun is split off;
#: the GPU interpolates it per pixel) and the lat-long source height they are summed from
#: (:func:`relightviewer.diffuse.exact_irradiance_map`, ~0.2 s for a 1k probe, only for probes
#: whose SH is off tolerance: :func:`diffuse_of`).  A sphere under
#: studio_small_03's softboxes against the exact sum, p90: 7.0 % at 16², 3.0 % at 24², 1.6 % at 32²
#: (tests/render/test_render_reference_numpy.py; the dim band past a softbox's terminator).
IRRADIANCE_CUBE_SIZE = 32
IRRADIANCE_SOURCE_HEIGHT = 64
#: Rows of the quick stand-in a large lat-long probe is lit with while it is prepared in full.
PREVIEW_HEIGHT = 128
#: Face size of the exact cube the SH error is measured on (~0.07 s for a 1k probe); the
#: :data:`IRRADIANCE_CUBE_SIZE` cube is computed only when that error says the SH will not do.
SH_ERROR_CUBE_SIZE = 16
#: The SH model lights a probe when its p90 relative error against the exact irradiance cube is at
#: most this; otherwise the cube does (``FrameLighting.diffuse_model``).
SH_TOLERANCE = 0.02

#: Whole probes up to this size keep their source array (no copy) so their sun is split from
#: the capture; larger ones are split from their cube.
_MAX_KEPT_SOURCE_BYTES = 64 << 20
#: Largest sun region (sr) accepted when splitting a resampled cube: resampling spreads a 0.5°
#: sun over a few texels (4× detect_sun's default).
_CUBE_SUN_SOLID_ANGLE = 2e-2


@dataclass(frozen=True, eq=False)
class Environment:
    """An environment cube map for the GPU, immutable.

    ``key`` is unique for the content — ``(probe name, version, "whole" | "sun-free")`` — so the
    renderer uploads each environment once and frees its textures when no session holds it.

    Attributes
    ----------
    key : tuple
    name : str
        For status lines (``"park"``, ``"park (sun split off)"``).
    cube : (6, N, N, 3) float32
        Radiance, OpenGL face order (shared/DESIGN.md), read-only.
    glossy : tuple of (6, n, n, 3) float32
        Prefiltered glossy levels, roughness ``i / (len − 1)``; empty: the renderer reads the
        cube's box-filtered mip chain at level ``roughness · log2(N)``.
    """

    key: tuple
    name: str
    cube: np.ndarray
    glossy: tuple = ()

    @property
    def size(self) -> int:
        return int(self.cube.shape[1])

    @property
    def max_lod(self) -> float:
        return float(math.floor(math.log2(self.size)))


@dataclass(frozen=True, eq=False)
class FrameLighting:
    """What one frame is lit with — the value the renderer draws (:meth:`LightingSession.resolve`).

    Attributes
    ----------
    name : str
        The lighting as the probe switch names it (a probe, :data:`BLEND`, :data:`TIME_OF_DAY`).
    environment : Environment
        Background, reflections, glossy lobes.
    environment_b : Environment or None
        Second environment of a blend, mixed on the GPU as ``(1 − weight)·a + weight·b``.
    weight : float
    irradiance_sh : (9, 3) float32
        Order-2 SH coefficients of the diffuse irradiance E (of the sun-free remainder when
        ``sun`` is set), basis of :func:`relightviewer.diffuse.sh.sh_basis`.
    sun : SunInfo or None
        The directional sun (probe axes), lit as ``max(0, n·s)·E_sun`` and drawn back into the
        background as a disc; ``None`` when the environment still contains its sun.
    shadows : bool
        The sun casts shadows (a shadow map).
    probes : tuple of str
        The probes lit with (for status lines and tests).
    pending_sun : tuple of str
        Whole probes whose sun is not known yet (lit whole meanwhile): they wait for
        :meth:`LightingSession.prepare_sun_split` (``resolve(wait_for_sun=False)``).
    diffuse_model : str
        How the diffuse light is represented: ``"sh9"`` (order-2 SH, within
        :data:`SH_TOLERANCE` of exact), ``"cube"`` (the exact irradiance cube map sampled per pixel)
        or ``"given"`` (the user's own diffuse probe, as it is).
    irradiance, irradiance_b : Environment or None
        The irradiance cube maps E (``diffuse_model`` ``"cube"``/``"given"``; ``irradiance_b`` of a blend).
    sh_error : float
        p90 relative error of the SH irradiance against the exact cube for the probes lit (what
        choosing SH would cost; 0 for a given diffuse probe).
    key : tuple
        Equal for equal lightings: the renderer redraws only when it changes.
    """

    name: str
    environment: Environment
    environment_b: Environment | None
    weight: float
    irradiance_sh: np.ndarray
    sun: SunInfo | None
    shadows: bool
    probes: tuple
    pending_sun: tuple = ()
    diffuse_model: str = "sh9"
    irradiance: Environment | None = None
    irradiance_b: Environment | None = None
    sh_error: float = 0.0
    key: tuple = field(default=(), repr=False)

    def summary(self) -> str:
        """A short line for the panel (``"sun + SH9, 0.8 % off exact"``,
        ``"sun + exact irradiance cube (SH9 9.1 % off)"``, ``"given diffuse probe"``)."""
        sun = "sun + " if self.sun is not None else ""
        if self.diffuse_model == "given":
            return f"{sun}given diffuse probe"
        if self.diffuse_model == "cube":
            return f"{sun}exact irradiance cube (SH9 {100 * self.sh_error:.1f} % off)"
        return f"{sun}SH9, {100 * self.sh_error:.1f} % off exact"

    def describe(self) -> str:
        """One line for ``render -v`` and the lighting panel: the sun light, the diffuse model and
        what it costs against the exact irradiance (e.g. ``"sun split off (elevation 42.0°, 31 % of
        the power); diffuse: exact irradiance cube 32² (SH9 would be 66 % off, p90)"``)."""
        parts = []
        if self.sun is not None:
            d = np.asarray(self.sun.direction, dtype=np.float64)
            elevation = math.degrees(math.asin(max(-1.0, min(1.0, float(d[1])))))
            share = 100 * float(self.sun.power_fraction)
            sun = f"sun split off (elevation {elevation:.1f}°, {share:.0f} % of the power"
            parts.append(sun + (", shadowed)" if self.shadows else ", no shadows)"))
        elif self.pending_sun:
            parts.append("sun not looked for yet (lit whole)")
        else:
            parts.append("no sun")
        if self.diffuse_model == "given":
            diffuse = "the given diffuse probe, as it is"
        elif self.diffuse_model == "cube":
            size = self.irradiance.size if self.irradiance is not None else IRRADIANCE_CUBE_SIZE
            diffuse = (f"exact irradiance cube {size}² (SH9 would be {100 * self.sh_error:.1f} % off, p90; "
                       f"tolerance {100 * SH_TOLERANCE:.0f} %)")
        else:
            diffuse = f"SH9 ({100 * self.sh_error:.1f} % off the exact irradiance, p90)"
        return f"{'; '.join(parts)}; diffuse: {diffuse}"


@dataclass
class PreparedProbe:
    """A probe ready to add (:meth:`LightingSession.prepare_probe`, worker-safe)."""

    name: str
    cube: np.ndarray  # (6, N, N, 3) float32
    irradiance_sh: np.ndarray  # (9, 3) float32
    glossy: tuple = ()
    sun: SunInfo | None = None  # given: the cube is already sun-free
    source: tuple | None = None  # (image, layout) kept for the sun split
    irradiance: np.ndarray | None = None  # (6, n, n, 3) float32 exact (or given) irradiance E
    sh_error: float = 0.0  # p90 relative error of irradiance_sh against it
    diffuse_given: bool = False  # the irradiance is the user's diffuse probe: lit as it is, never split


@dataclass
class PreparedSunSplit:
    """A probe's sun split off (:meth:`LightingSession.prepare_sun_split`): the sun-free remainder
    cube, its SH and exact irradiance, or ``None`` for all when the probe has no detected sun."""

    name: str
    cube: np.ndarray | None
    irradiance_sh: np.ndarray | None
    sun: SunInfo | None
    version: int = 0  # of the probe it was computed from: a replaced probe drops it
    irradiance: np.ndarray | None = None
    sh_error: float = 0.0


@dataclass
class PreparedDay:
    """A day of probes ready to add: the :class:`~relightviewer.lighting.TimeOfDay`, its sun-free
    remainders as cube maps and their exact irradiance (:meth:`LightingSession.prepare_time_of_day`)."""

    day: object  # TimeOfDay
    cubes: list  # (6, N, N, 3) float32 per probe, in day order
    irradiance: list = field(default_factory=list)  # (irradiance cube, sh_error) per probe

    @property
    def names(self):
        return self.day.names

    def at(self, hour: float, clamp: bool = False):
        return self.day.at(hour, clamp=clamp)


@dataclass(frozen=True)
class _Light:
    """What a probe lights with: its environment, SH and exact irradiance (and the sun, when split)."""

    env: Environment
    sh: np.ndarray
    irradiance: Environment
    sh_error: float
    sun: SunInfo | None = None
    given: bool = False


@dataclass
class _Probe:
    name: str
    version: int
    whole: _Light
    source: tuple | None
    listed: bool = True
    #: sun split: None (not looked for), False (no sun, or nothing to split), or the sun-free _Light
    split: object = None

    @property
    def env(self) -> Environment:
        return self.whole.env

    @property
    def sh(self) -> np.ndarray:
        return self.whole.sh

    @property
    def sun(self) -> SunInfo | None:
        return self.whole.sun

    def sun_known(self) -> bool:
        return self.split is not None

    def light(self) -> _Light:
        """The sun-free split with its directional sun once known, else the whole probe."""
        return self.split if isinstance(self.split, _Light) else self.whole


def diffuse_of(latlong: np.ndarray, window=SH_WINDOW, error_sh=None) -> tuple[np.ndarray, np.ndarray, float]:
    """The two diffuse representations of a checked lat-long probe and what SH costs:
    ``(sh (9, 3) float32, irradiance cube (6, n, n, 3) float32, sh p90 relative error)``.

    The error of ``error_sh`` (default: the ``sh`` computed here) is measured against the exact
    irradiance (direct summation over an area-downsampled source) at the texels of a
    :data:`SH_ERROR_CUBE_SIZE` cube, relative to ``max(E, 1 % of the mean E)`` so that dark
    directions do not dominate.  Within :data:`SH_TOLERANCE` that cube is returned (it lights only
    in a blend with a probe that needs a cube); beyond it the :data:`IRRADIANCE_CUBE_SIZE` cube the
    renderer then samples per pixel.
    """
    arrays = [latlong] if error_sh is None else [latlong, error_sh]
    params = (window, SH_ERROR_CUBE_SIZE, IRRADIANCE_CUBE_SIZE, IRRADIANCE_SOURCE_HEIGHT, SH_TOLERANCE)
    return _memo("diffuse_of", arrays, params, lambda: _diffuse_of(latlong, window, error_sh))


def _diffuse_of(latlong: np.ndarray, window, error_sh) -> tuple[np.ndarray, np.ndarray, float]:
    from relightviewer.diffuse.exact import exact_irradiance_map

    sh = sh_irradiance_coeffs_of(latlong, window)
    exact = exact_irradiance_map(latlong, "cube", SH_ERROR_CUBE_SIZE, source_height=IRRADIANCE_SOURCE_HEIGHT,
                                 finite="allow")  # fmt: skip
    error = _sh_error(sh if error_sh is None else error_sh, exact)
    if error > SH_TOLERANCE:
        exact = exact_irradiance_map(latlong, "cube", IRRADIANCE_CUBE_SIZE, source_height=IRRADIANCE_SOURCE_HEIGHT,
                                     finite="allow")  # fmt: skip
    return sh, np.ascontiguousarray(exact, np.float32), error


def _memo(name: str, arrays, params, compute):
    """``compute()`` remembered by the content of ``arrays``, in memory and in the cache folder
    (:data:`relightviewer.lighting.memo.LIGHTING_MEMO`)."""
    from relightviewer.lighting.memo import LIGHTING_MEMO

    return LIGHTING_MEMO.get_or_compute(name, arrays, params, compute, disk=True)


def sh_irradiance_coeffs_of(latlong: np.ndarray, window=SH_WINDOW) -> np.ndarray:
    """Order-2 SH irradiance ``(9, 3) float32`` of a checked lat-long probe (``window``: see
    :func:`relightviewer.diffuse.sh.sh_irradiance_coeffs`)."""
    from relightviewer.diffuse.sh import sh_irradiance_coeffs, sh_project

    return sh_irradiance_coeffs(sh_project(latlong, order=2, finite="allow"), window).astype(np.float32)


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=np.float32)
    if a.flags.writeable:
        a = a.view()
        a.flags.writeable = False
    return a


def _check_sh(sh, what: str) -> np.ndarray:
    """Order-2 SH irradiance ``(9, 3)`` as read-only float32 (:func:`relightviewer.validate.check_sh_coeffs`)."""
    from relightviewer.validate import check_sh_coeffs

    if np.asarray(sh).size != 27:
        raise InputError(f"{what}: the renderer needs order-2 SH irradiance (9, 3), got shape {np.shape(sh)}")
    return _readonly(check_sh_coeffs(np.asarray(sh).reshape(9, 3), f"{what}: SH irradiance"))


def _sh_error(sh, irradiance: np.ndarray) -> float:
    """p90 relative error of SH irradiance ``sh`` against an irradiance cube (see :func:`diffuse_of`)."""
    from relightviewer.diffuse.sh import sh_evaluate
    from relightviewer.probe.layouts import cube_directions

    exact = np.asarray(irradiance, np.float64)
    approx = np.maximum(sh_evaluate(np.asarray(sh, np.float64), cube_directions(exact.shape[1])), 0.0)
    rel = np.abs(approx - exact) / np.maximum(exact, 0.01 * max(float(exact.mean()), 1e-30))
    return float(np.percentile(rel, 90))


def _sun_key(sun: SunInfo | None) -> tuple:
    if sun is None:
        return ()
    return (tuple(np.round(np.asarray(sun.direction, np.float64), 12)),
            tuple(np.asarray(sun.irradiance, np.float64)), float(sun.solid_angle), float(sun.angular_radius))


class LightingSession:
    """The probe set, the lighting mode and the sun splits; :meth:`resolve` gives each frame's lighting.

    Parameters
    ----------
    cube_size : int, optional
        Face size for probes converted from other layouts (default: lat-long width / 4,
        :func:`relightviewer.lighting.probes.default_cube_size`).
    sh_window : str or None
        SH window for the diffuse lighting computed from a probe (see
        :func:`relightviewer.diffuse.sh.sh_irradiance_coeffs`); ``None`` is the plain series.
    """

    def __init__(self, *, cube_size: int | None = None, sh_window=SH_WINDOW) -> None:
        self.cube_size = cube_size
        self.sh_window = sh_window
        self._probes: dict[str, _Probe] = {}
        self._sources: dict = {}  # name -> ProbeSource: the scene's probes (and a replaced scene's)
        self._scene_probe_names: set[str] = set()
        self._versions: dict[str, int] = {}
        self._order: list[str] = []  # the probe switch's order: first added or given first
        self._current: str = NEUTRAL
        self._mode: str | None = None  # None (the current probe), BLEND or TIME_OF_DAY
        self._blend: tuple[str, str, float] | None = None
        self._day: PreparedDay | None = None
        self._day_names: list[str] = []
        self._day_state = None  # LightingState shown last
        #: bumped whenever what :meth:`resolve` returns may have changed
        self.version = 0
        #: CPU work done (benchmarks, tests): probe conversions and sun splits
        self.stats = {"probes_prepared": 0, "sun_splits": 0}
        #: the last :meth:`resolve` result (the panel's "what lights the frame" line)
        self.last_frame: FrameLighting | None = None
        grey = np.full((6, 4, 4, 3), 0.5, np.float32)
        self.add_probe(PreparedProbe(NEUTRAL, grey, probe_irradiance_sh(grey, "cube", None),
                                     irradiance=np.full((6, 4, 4, 3), 0.5 * math.pi, np.float32)),
                       listed=False)  # fmt: skip

    # -- the probe set ---------------------------------------------------------------------------
    def prepare_probe(self, name: str, image, layout: str | None = None, *, irradiance_sh=None, diffuse=None,
                      glossy_levels=None, sun: SunInfo | None = None,
                      progress: ProgressFn | None = None) -> PreparedProbe:  # fmt: skip
        """CPU part of adding a probe (worker-safe): the cube map and the SH irradiance.

        Parameters
        ----------
        name : str
        image : (H, W, 3) or (6, N, N, 3) array
            Radiance in ``layout`` (detected from the shape when ``None``), any layout the probe
            module converts (lat-long, cube, cross, strip, angular map, mirror ball).
        irradiance_sh : (9, 3) array, optional
            SH coefficients of the irradiance; computed from the probe when neither this nor
            ``diffuse`` is given.
        diffuse : (h, 2h, 3) or (6, n, n, 3) array, optional
            A precomputed diffuse (irradiance) probe of this probe: it lights as it is (an
            irradiance cube map sampled per pixel), and the probe's sun is not split off.
        glossy_levels : list of arrays, optional
            Up to :data:`MAX_GLOSSY_LEVELS` prefiltered glossy probes, level ``i`` for roughness
            ``i / (len − 1)``.
        sun : SunInfo, optional
            ``image`` is already sun-free and this is its sun (``irradiance_sh`` should then be
            the remainder's).
        """
        if sun is not None and not isinstance(sun, SunInfo):
            raise InputError(f"probe {name!r}: sun must be a SunInfo (relightviewer.diffuse.sun) or None, "
                             f"got {type(sun).__name__}")
        from relightviewer.validate import check_probe

        layout = guess_layout(image, layout)
        image = check_probe(image, layout, f"probe {name!r}")  # the one NaN/inf scan of this probe
        report(progress, 0.1, f"{layout} -> cube map")
        size = None if layout == "cube" else self.cube_size
        cube = _memo("probe_to_cube", [image], (layout, size),
                     lambda: probe_to_cube(image, layout, size, finite="allow"))  # fmt: skip
        report(progress, 0.6, "diffuse irradiance (SH and exact)")
        given = diffuse is not None
        if given:
            from relightviewer.validate import check_probe as _check

            d_layout = guess_layout(diffuse)
            diffuse = _check(diffuse, d_layout, f"probe {name!r}: diffuse map")
            sh = _check_sh(diffuse_map_sh(diffuse, d_layout, finite="allow"), f"probe {name!r}: diffuse map")
            irradiance = probe_to_cube(diffuse, d_layout, min(default_cube_size(diffuse, d_layout), 64),
                                       finite="allow")  # fmt: skip
            sh_error = 0.0
        else:
            given_sh = None if irradiance_sh is None else _check_sh(irradiance_sh, f"probe {name!r}")
            computed, irradiance, sh_error = diffuse_of(probe_to_latlong(image, layout, finite="allow"),
                                                        self.sh_window, given_sh)  # fmt: skip
            sh = computed if given_sh is None else given_sh
        glossy = ()
        if glossy_levels:
            if len(glossy_levels) > MAX_GLOSSY_LEVELS:
                raise InputError(f"probe {name!r}: at most {MAX_GLOSSY_LEVELS} glossy levels, got {len(glossy_levels)}")
            try:
                glossy = tuple(_readonly(probe_to_cube(np.asarray(g))) for g in glossy_levels)
            except (ValueError, InputError) as exc:
                raise InputError(f"probe {name!r}: bad glossy level ({exc})") from exc
        source = (image, layout) if sun is None and image.nbytes <= _MAX_KEPT_SOURCE_BYTES else None
        report(progress, 1.0, "ready")
        self.stats["probes_prepared"] += 1
        return PreparedProbe(name, _readonly(cube), _check_sh(sh, f"probe {name!r}"), glossy, sun,
                             None if given else source, _readonly(irradiance), sh_error, given)  # fmt: skip

    def add_probe(self, prepared: PreparedProbe, *, select: bool = True, listed: bool = True) -> str:
        """Add (or replace, bumping its version) a prepared probe; ``select`` makes it the lighting
        (ending a blend or time of day).  Returns its name."""
        name = prepared.name
        version = self._versions.get(name, 0) + 1
        self._versions[name] = version
        kind = "whole" if prepared.sun is None else "sun-free"
        env = Environment((name, version, kind), name, _readonly(prepared.cube), tuple(prepared.glossy))
        irradiance = prepared.irradiance
        sh_error = float(prepared.sh_error)
        if irradiance is None:  # added without its exact irradiance: compute it now
            _, irradiance, sh_error = diffuse_of(probe_to_latlong(prepared.cube, "cube", finite="allow"), None,
                                                 prepared.irradiance_sh)  # fmt: skip
        irr = Environment((name, version, kind + " E"), f"{name} (irradiance)", _readonly(irradiance))
        whole = _Light(env, _check_sh(prepared.irradiance_sh, f"probe {name!r}"), irr, sh_error, prepared.sun,
                       prepared.diffuse_given)  # fmt: skip
        entry = _Probe(name, version, whole, prepared.source, listed)
        if prepared.sun is not None or prepared.diffuse_given:
            entry.split = False  # given sun-free (or with its own diffuse probe): nothing to split off
        self._probes[name] = entry
        if name not in self._order:
            self._order.append(name)
        if select:
            self._current, self._mode = name, None
        self.version += 1
        return name

    def set_probe(self, name: str, image, layout: str | None = None, *, select: bool = True, **options) -> str:
        """Prepare and add a probe at once (the command line, tests): see :meth:`prepare_probe`.
        ``image`` may also be a path (read with :func:`relightviewer.probe.io.read_probe`) or a
        :class:`~relightviewer.scene.ProbeSource`."""
        image, layout = self._load(image, layout)
        return self.add_probe(self.prepare_probe(name, image, layout, **options), select=select)

    def prepare_file(self, path, progress: ProgressFn | None = None, *, name: str | None = None,
                     preview=None) -> PreparedProbe:  # fmt: skip
        """CPU part of opening a probe file of any layout (worker-safe); named after the file's stem.

        ``preview``: called first with a :meth:`prepare_preview` of a lat-long larger than
        :data:`PREVIEW_HEIGHT` (the viewer lights with it until the full probe is ready)."""
        from relightviewer.probe.io import read_probe

        path = Path(path)
        report(progress, 0.0, f"reading {path.name}")
        image, layout = read_probe(path)
        name = name or path.stem
        if preview is not None and layout == "latlong" and image.shape[0] > PREVIEW_HEIGHT:
            preview(self.prepare_preview(name, image))
        return self.prepare_probe(name, image, layout, progress=sub_range(progress, 0.2, 1.0))

    def prepare_preview(self, name: str, latlong: np.ndarray) -> PreparedProbe:
        """A quick stand-in for a large lat-long probe (worker-safe, ~0.1 s for 1k): box-averaged
        to :data:`PREVIEW_HEIGHT` rows (power kept), a 64² cube, its SH and a 16² exact irradiance; the
        full :meth:`prepare_probe` replaces it (a new version: its sun look-up starts again)."""
        from relightviewer.diffuse.exact import box_downsample_latlong, exact_irradiance_map
        from relightviewer.validate import check_probe

        image = check_probe(latlong, "latlong", f"probe {name!r}")
        k = max(1, image.shape[0] // PREVIEW_HEIGHT)
        while image.shape[0] % k or image.shape[1] % k:  # the largest factor that divides both sides
            k -= 1
        small = box_downsample_latlong(image, k)  # solid-angle weighted: the power kept exactly
        cube = probe_to_cube(small, "latlong", 64, finite="allow")
        sh = sh_irradiance_coeffs_of(small, self.sh_window)  # and the 16² exact cube only
        irradiance = exact_irradiance_map(small, "cube", SH_ERROR_CUBE_SIZE, source_height=IRRADIANCE_SOURCE_HEIGHT,
                                          finite="allow")  # fmt: skip
        sh_error = _sh_error(sh, irradiance)
        return PreparedProbe(name, _readonly(cube), _check_sh(sh, f"probe {name!r}"), (), None, None,
                             _readonly(irradiance), sh_error, False)  # fmt: skip

    @staticmethod
    def _load(image, layout):
        from relightviewer.scene.model import ProbeSource

        if isinstance(image, ProbeSource):
            loaded, own = image.load()
            return loaded, layout or own
        if isinstance(image, (str, Path)):
            from relightviewer.probe.io import read_probe

            return read_probe(image, layout)
        return image, layout

    def set_scene(self, scene, *, keep: bool = False) -> None:
        """Take a scene's probes as loadable sources (loaded on first use).

        A scene with probes replaces the previous scene's (their loaded copies are dropped) and its
        default probe is loaded and selected — unless ``keep``, which keeps every probe and the
        current lighting (the default is then selected only when nothing was).  A scene without
        probes keeps the current lighting and the previous scene's probes selectable.
        """
        probes = list(getattr(scene, "probes", []) or [])
        if not probes:
            return
        if not keep:
            for name in self._scene_probe_names:
                self._sources.pop(name, None)
                if name in self._probes and name not in (NEUTRAL,):
                    del self._probes[name]
                    self._versions[name] = self._versions.get(name, 0) + 1
                if name in self._order:
                    self._order.remove(name)
            if self._blend is not None and not all(n in self._probes for n in self._blend[:2]):
                self._blend = None
            self._drop_day()
            self._scene_probe_names = set()
        for p in probes:
            self._sources[p.name] = p
            self._scene_probe_names.add(p.name)
            if p.name not in self._order:
                self._order.append(p.name)
        if not keep or self._current == NEUTRAL:
            self._current, self._mode = NEUTRAL, None
            self.select(scene.default_probe or probes[0].name)
        self.version += 1

    def _drop_day(self) -> None:
        for n in self._day_names:
            self._probes.pop(n, None)
        self._day, self._day_names, self._day_state = None, [], None
        if self._mode == TIME_OF_DAY:
            self._mode = None

    def probe_names(self) -> list[str]:
        """The probe switch: listed probes, the scene's not-yet-loaded ones, then the blend and the
        time of day once set."""
        names = [n for n in self._order
                 if (n in self._probes and self._probes[n].listed) or (n not in self._probes and n in self._sources)]
        if self._blend is not None:
            names.append(BLEND)
        if self._day is not None:
            names.append(TIME_OF_DAY)
        return names

    def is_ready(self, name: str) -> bool:
        """Whether selecting ``name`` needs no CPU work (else :meth:`prepare_source` in a worker)."""
        if name == BLEND:
            return self._blend is not None
        if name == TIME_OF_DAY:
            return self._day is not None
        return name in self._probes

    @property
    def current(self) -> str:
        """The lighting's name in the probe switch."""
        return self._mode or self._current

    @property
    def current_probe(self) -> str:
        """The probe a single-probe lighting uses (the blend's first probe while blending)."""
        return self._current

    def prepare_source(self, name: str, progress: ProgressFn | None = None) -> PreparedProbe:
        """CPU part of loading one of the scene's probes (worker-safe)."""
        source = self._sources.get(name)
        if source is None:
            raise InputError(f"no probe named {name!r}; known: {', '.join(self.probe_names()) or 'none'}")
        report(progress, 0.0, f"reading {source.file.name if source.file else name}")
        image, layout = source.load()
        return self.prepare_probe(name, image, layout, progress=sub_range(progress, 0.2, 1.0))

    def select(self, name: str) -> None:
        """Light with ``name``: a probe (a scene probe is loaded now when it is not yet),
        :data:`BLEND` or :data:`TIME_OF_DAY` (the last blend / hour set)."""
        if name == self.current and (self._mode is not None or name in self._probes):
            return
        if name == BLEND:
            if self._blend is None:
                raise InputError("no blend set yet")
            self._mode = BLEND
            self._current = self._blend[0]
        elif name == TIME_OF_DAY:
            if self._day is None or self._day_state is None:
                raise InputError("the time of day has not been computed yet")
            self._mode = TIME_OF_DAY
        else:
            if name not in self._probes:
                if name not in self._sources:
                    raise InputError(f"no probe named {name!r}; known: {', '.join(self.probe_names()) or 'none'}")
                self.add_probe(self.prepare_source(name), select=False)
            self._current, self._mode = name, None
        self.version += 1

    def probe_times(self) -> dict[str, float]:
        """``{probe name: capture hour}`` of the scene's probes that carry a time."""
        return {n: float(s.time) for n, s in self._sources.items()
                if n in self._scene_probe_names and s.time is not None}  # fmt: skip

    def cpu_probe(self, name: str) -> PreparedProbe:
        """The probe ``name`` as added (its cube and SH) — e.g. to blend on the CPU or save."""
        p = self._probes.get(name)
        if p is None:
            raise InputError(f"no loaded probe named {name!r}")
        w = p.whole
        return PreparedProbe(name, w.env.cube, w.sh, w.env.glossy, w.sun, p.source, w.irradiance.cube, w.sh_error,
                             w.given)  # fmt: skip

    # -- blends ------------------------------------------------------------------------------------
    def set_blend(self, a: str, b: str, weight: float) -> None:
        """Light with ``(1 − weight)·a + weight·b``, shown as :data:`BLEND`.

        Nothing is converted: the renderer mixes the two cubes per pixel, the SH irradiance is
        the same blend of the two probes' coefficients (irradiance is linear in radiance); with
        sun shadows the blend has **one** sun (:func:`relightviewer.lighting.interpolate_sun`).
        Scene probes not loaded yet are loaded now (a GUI prepares them in a worker first).
        """
        from relightviewer.lighting.blend import check_weight

        w = float(check_weight(weight))
        for n in (a, b):
            if n in (BLEND, TIME_OF_DAY):
                raise InputError(f"cannot blend {n!r}: blend two probes")
            if n not in self._probes:
                if n not in self._sources:
                    raise InputError(f"no probe named {n!r}; known: {', '.join(self.probe_names()) or 'none'}")
                self.add_probe(self.prepare_source(n), select=False)
        self._blend = (a, b, w)
        self._mode, self._current = BLEND, a
        self.version += 1

    @property
    def blend(self) -> tuple[str, str, float] | None:
        """``(a, b, weight)`` of the blend last set, or ``None``."""
        return self._blend

    # -- time of day ----------------------------------------------------------------------------------
    def prepare_time_of_day(self, scene, progress: ProgressFn | None = None) -> PreparedDay:
        """The scene's day of probes (worker-safe, ~0.1–1 s): each probe's sun split off, the solar
        path fitted (:meth:`relightviewer.lighting.TimeOfDay.from_scene`), the remainders as cubes."""
        from relightviewer.lighting.timeofday import TimeOfDay

        if scene is None:
            raise InputError("no scene, so no time of day")
        day = TimeOfDay.from_scene(scene, progress=sub_range(progress, 0.0, 0.6))
        return self._prepare_day(day, sub_range(progress, 0.6, 1.0))

    def _prepare_day(self, day, progress: ProgressFn | None = None) -> PreparedDay:
        cubes, irradiance = [], []
        for k, remainder in enumerate(day.remainders):
            report(progress, k / len(day), f"cube map and irradiance of {day.names[k]}")
            cubes.append(_memo("probe_to_cube", [remainder], ("latlong", self.cube_size),
                               lambda r=remainder: probe_to_cube(r, "latlong", self.cube_size, finite="allow")))
            _, exact, err = diffuse_of(remainder, self.sh_window, day.at(day.times[k]).irradiance_sh)
            irradiance.append((exact, err))
        return PreparedDay(day, cubes, irradiance)

    def set_time_of_day(self, prepared: PreparedDay | object) -> list[str]:
        """Take a day of probes (a :class:`PreparedDay`, or a bare ``TimeOfDay`` whose remainders
        are converted now): each sun-free remainder is kept once with its sun, so each hour is
        only a blend weight, an SH blend and one moved sun.  Returns the remainders' names."""
        if not isinstance(prepared, PreparedDay):
            prepared = self._prepare_day(prepared)
        day = prepared.day
        if len(prepared.cubes) != len(day):
            raise InputError(f"time of day: {len(day)} probes but {len(prepared.cubes)} cubes")
        self._drop_day()
        names = [f"{TIME_OF_DAY} {i}" for i in range(len(day))]
        for k, name in enumerate(names):
            sh = day.at(day.times[k]).irradiance_sh
            exact, err = prepared.irradiance[k] if prepared.irradiance else (None, 0.0)
            self.add_probe(PreparedProbe(name, prepared.cubes[k], sh, sun=day.suns[k], irradiance=exact, sh_error=err),
                           select=False, listed=False)  # a remainder has nothing more to split off
        self._day, self._day_names = prepared, names
        self.version += 1
        return names

    def set_hour(self, hour: float):
        """Light with the day at ``hour`` (clamped to its range), shown as :data:`TIME_OF_DAY`:
        two remainders cross-faded, their SH blended and the one sun moved along its path.
        Returns the :class:`~relightviewer.lighting.LightingState` (~0.1 ms)."""
        if self._day is None:
            raise InputError("no time of day: set_time_of_day() first")
        return self.set_state(self._day.at(hour, clamp=True))

    def set_state(self, state):
        """Light with a :class:`~relightviewer.lighting.LightingState` of the day set with
        :meth:`set_time_of_day` (``state.lower``/``upper`` index its probes)."""
        if not self._day_names:
            raise InputError("no time of day: set_time_of_day() first")
        n = len(self._day_names)
        if not (0 <= state.lower < n and 0 <= state.upper < n):
            raise InputError(f"the lighting state refers to probes {state.lower} and {state.upper}, but the day "
                             f"has {n}")  # fmt: skip
        _check_sh(state.irradiance_sh, "time of day")
        if state.sun is not None and not isinstance(state.sun, SunInfo):
            raise InputError(f"state.sun must be a SunInfo or None, got {type(state.sun).__name__}")
        self._day_state = state
        self._mode = TIME_OF_DAY
        self.version += 1
        return state

    @property
    def day(self) -> PreparedDay | None:
        return self._day

    @property
    def day_state(self):
        """The :class:`~relightviewer.lighting.LightingState` of the hour shown last, or ``None``."""
        return self._day_state

    # -- the sun ---------------------------------------------------------------------------------------
    def _sources_of(self, name: str) -> list[str]:
        if name == BLEND and self._blend is not None:
            return list(self._blend[:2])
        if name == TIME_OF_DAY:
            return []  # the day's remainders come with their suns
        return [name]

    def sun_status(self, name: str | None = None) -> bool | None:
        """Whether the lighting ``name`` (default: the current one) has a detected sun: True /
        False, or ``None`` while a whole probe's sun has not been looked for."""
        name = self.current if name is None else name
        if name == TIME_OF_DAY:
            return self._day_state is not None and self._day_state.sun is not None
        if name not in self._probes and name not in self._sources and name != BLEND:
            raise InputError(f"no probe named {name!r}; known: {', '.join(self.probe_names()) or 'none'}")
        found = []
        for n in self._sources_of(name):
            p = self._probes.get(n)
            found.append(None if p is None or not p.sun_known() else p.light().sun is not None)
        return True if True in found else (None if None in found or not found else False)

    def sun_pending(self, name: str | None = None) -> list[str]:
        """Loaded whole probes of the lighting ``name`` whose sun has not been looked for."""
        name = self.current if name is None else name
        return [n for n in self._sources_of(name) if n in self._probes and not self._probes[n].sun_known()]

    def prepare_sun_split(self, name: str, progress: ProgressFn | None = None) -> PreparedSunSplit:
        """Split the sun off the loaded probe ``name`` (worker-safe, ~0.15 s for a 512×256 sky):
        detect it, take it out, the remainder as a cube with its SH irradiance."""
        p = self._probes.get(name)
        if p is None:
            raise InputError(f"no loaded probe named {name!r}")
        options = {}
        if p.source is not None:
            image, layout = p.source
            size = p.env.size if layout != "cube" else None
        else:
            image, layout, size = p.env.cube, "cube", None
            options["max_solid_angle"] = _CUBE_SUN_SOLID_ANGLE
        report(progress, 0.3, "looking for the sun")
        size = size or default_cube_size(image, layout)
        cube, sh, sun = _memo("split_probe_sun", [image], (layout, size, self.sh_window, sorted(options.items())),
                              lambda: split_probe_sun(image, layout, size, self.sh_window, **options))  # fmt: skip
        self.stats["sun_splits"] += 1
        irradiance, sh_error = None, 0.0
        if sun is not None:
            report(progress, 0.8, "irradiance of the sun-free sky")
            _, irradiance, sh_error = diffuse_of(probe_to_latlong(cube, "cube", finite="allow"), self.sh_window, sh)
        report(progress, 1.0, "sun split off" if sun is not None else "no sun")
        return PreparedSunSplit(name, cube, sh, sun, p.version, irradiance, sh_error)

    def set_sun_split(self, prepared: PreparedSunSplit) -> bool:
        """Attach a sun split to its probe.  Returns whether the probe has a sun; a split of a
        probe that is gone or was replaced meanwhile is dropped (False)."""
        p = self._probes.get(prepared.name)
        if p is None or p.version != prepared.version:
            return False
        if prepared.sun is None:
            p.split = False
        else:
            env = Environment((p.name, p.version, "sun-free"), f"{p.name} (sun split off)",
                              _readonly(probe_to_cube(prepared.cube, "cube")))  # fmt: skip
            sh = _check_sh(prepared.irradiance_sh, f"probe {p.name!r}")
            irradiance, err = prepared.irradiance, prepared.sh_error
            if irradiance is None:
                _, irradiance, err = diffuse_of(probe_to_latlong(env.cube, "cube", finite="allow"), None, sh)
            irr = Environment((p.name, p.version, "sun-free E"), f"{p.name} (sun-free irradiance)",
                              _readonly(irradiance))  # fmt: skip
            p.split = _Light(env, sh, irr, float(err), prepared.sun)
        self.version += 1
        return prepared.sun is not None

    # -- the frame -------------------------------------------------------------------------------------
    def resolve(self, sun_shadows: bool = False, *, wait_for_sun: bool = True) -> FrameLighting:
        """The lighting of the next frame.

        A whole probe's sun is split off and lit as a directional light whether or not it casts
        shadows (``sun_shadows`` only adds its visibility): the diffuse light of the sun-free
        remainder is smooth, so its SH or interpolated irradiance cube is accurate.  A probe whose
        sun was not looked for yet is split now (``wait_for_sun``, the command line) or lit whole
        meanwhile and listed in :attr:`FrameLighting.pending_sun` (the GUI splits it in a worker).
        The diffuse model is the SH where that is within :data:`SH_TOLERANCE` of exact, else the
        exact irradiance cube (for every probe of a blend alike), or the user's diffuse probe.
        """
        pending = self.sun_pending()
        if pending and wait_for_sun:
            for n in pending:
                self.set_sun_split(self.prepare_sun_split(n))
            pending = []
        if self._mode == TIME_OF_DAY:
            state = self._day_state
            la = self._probes[self._day_names[state.lower]].whole
            lb = self._probes[self._day_names[state.upper]].whole
            w = float(state.weight)
            names = (self._day_names[state.lower], self._day_names[state.upper])
            sh, sun = _check_sh(state.irradiance_sh, "time of day"), state.sun
        elif self._mode == BLEND:
            na, nb, w = self._blend
            la, lb = self._probes[na].light(), self._probes[nb].light()
            names = (na, nb)
            sh, sun = None, None
        else:
            la = lb = self._probes[self._current].light()
            names, w, sh, sun = (self._current,) * 2, 0.0, la.sh, la.sun
        if lb is la or w == 0.0:
            lb, w, names = None, 0.0, names[:1]
        elif w == 1.0:
            la, lb, w, names = lb, None, 0.0, names[1:]
        if self._mode == BLEND:  # SH and the one sun of the blend (by linearity; the sun moved)
            if lb is None:
                sh, sun = la.sh, la.sun
            else:
                from relightviewer.lighting.timeofday import interpolate_sun

                sh = _readonly((1.0 - w) * la.sh.astype(np.float64) + w * lb.sh.astype(np.float64))
                sun = interpolate_sun(la.sun, lb.sun, w) if (la.sun is not None or lb.sun is not None) else None
        lights = (la,) if lb is None else (la, lb)
        sh_error = max(x.sh_error for x in lights)
        if any(x.given for x in lights):
            model = "given"
        else:
            model = "sh9" if sh_error <= SH_TOLERANCE else "cube"
        irr_a = irr_b = None
        if model != "sh9":
            irr_a, irr_b = la.irradiance, (lb.irradiance if lb is not None else None)
        env_a, env_b = la.env, (lb.env if lb is not None else None)
        shadows = bool(sun_shadows and sun is not None)
        key = (env_a.key, env_b.key if env_b is not None else None, w, sh.tobytes(), _sun_key(sun), shadows, model,
               irr_a.key if irr_a is not None else None, irr_b.key if irr_b is not None else None)  # fmt: skip
        self.last_frame = FrameLighting(self.current, env_a, env_b, float(w), sh, sun, shadows, tuple(names),
                                        tuple(pending), model, irr_a, irr_b, float(sh_error), key)  # fmt: skip
        return self.last_frame

    def environments(self) -> list[Environment]:
        """Every environment the session holds (the renderer may keep these uploaded)."""
        out = []
        for p in self._probes.values():
            out += [p.whole.env, p.whole.irradiance]
            if isinstance(p.split, _Light):
                out += [p.split.env, p.split.irradiance]
        return out
