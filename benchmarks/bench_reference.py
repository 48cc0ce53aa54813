"""The reference: relightviewer's linear HDR frame against Mitsuba 3 (a path tracer) on the same scenes.

Issue 12, item 5.  For every model (a sphere, a torus, a shipped house) under every probe in
``../shared/data/probes`` the same scene is rendered twice:

* **ours**: :class:`~relightviewer.render.view.SceneView` headless (EGL), the renderer's *default*
  settings (``RenderSettings()`` with exposure 0: the linear frame ``--hdr-out`` writes), the
  probe given as a file as ``relightviewer render --probe`` gives it, every part a diffuse
  ``Material`` of albedo 0.5 without texture.  The frame is drawn at ``--ss``× the resolution
  and box-averaged (Mitsuba's box pixel filter integrates each pixel's area; at ``--ss 1`` pixels
  that straddle a crease or an internal depth edge compare a centre sample with an area mean).
* **reference**: Mitsuba 3 ``path`` integrator, ``max_depth=2`` (direct light only: one bounce of
  the environment, shadow rays, no interreflection), ``hide_emitters``, a two-sided ``diffuse``
  BSDF of reflectance 0.5, the identical triangles and vertex normals (a PLY written from the
  ``Part`` arrays), an ``envmap`` and a ``perspective`` sensor built from the same orbit camera
  (fov_y, aspect, eye, target, up).  No ground.

Probe orientation.  Our lat-long (shared/DESIGN.md): u = (x + 0.5)/W, φ = 2π(u − 0.5),
v = (y + 0.5)/H, θ = πv, d = (sin θ sin φ, cos θ, −sin θ cos φ).  Mitsuba's ``envmap`` (measured
with ``emitter.eval`` on an index image, see :func:`check_envmap_convention`): u = atan2(x, −z)/2π
with columns at (i + 0.5)/W (−Z at u = 0, +X at u = 0.25), rows at v = j/(H − 1), bilinear.  So
the bitmap handed to Mitsuba is our probe rolled by W/2 and resampled to rows θ_j = πj/(H' − 1):
each Mitsuba texel takes the value of the probe pixel that contains its direction, on a grid
``--env-upsample`` times finer, so Mitsuba sees the probe's piecewise-constant radiance (the
function whose pixel sums DESIGN.md's solid angles define) up to a 1/(2k)-pixel bilinear seam.
Before the table the script checks this end to end on a synthetic asymmetric probe (RGB =
1 + 0.8·(x, y, −z) plus a small bright spot off every axis): the background alone (environment
visible, no model) and a sphere lit by it must agree.

Metric.  Per pixel e = Σ_c |ours_c − ref_c| / Σ_c ref_c (RGB, no cancellation between channels),
over the pixels covered in both images (ours: every subsample hit the model; Mitsuba: alpha ≥
0.999), the mask eroded by ``--erode`` px (silhouette edge pixels out).  Columns: median and p90
of e; "bias": the median of (Σ ours / Σ ref − 1), signed.  The reference is the mean of two
independent renders (seeds 1 and 2, each ``--spp`` samples per pixel, in passes of at most
``--pass-spp``); "ref noise" is the median / p90 of |a − b| / ((a + b)/2) between them: the mean's
own error is about half that.

Mitsuba renders are cached on disk (``--cache``, default ``~/.cache/relightviewer/bench_reference``
or ``$RELIGHTVIEWER_REFERENCE_CACHE``), keyed by a hash of everything that determines them
(Mitsuba version and variant, probe file bytes, mesh arrays, camera, size, spp, seed, integrator):
rerunning after a renderer change costs only our frames.

Run (from the project root)::

    .venv/bin/python benchmarks/bench_reference.py                     # every probe x sphere, torus, house1
    .venv/bin/python benchmarks/bench_reference.py --quick             # 3 probes, small frames, few spp
    .venv/bin/python benchmarks/bench_reference.py --probes rooitou_park studio_small_03 --models sphere
    .venv/bin/python benchmarks/bench_reference.py --write benchmarks/reference.md   # keeps the prose above the marker

Needs ``mitsuba`` (the ``reference`` extra: ``.venv/bin/pip install mitsuba``).  The
``llvm_ad_rgb`` variant needs libLLVM >= 16 (Debian: ``apt-get install libllvm19``; the script sets
``DRJIT_LIBLLVM_PATH`` when it finds one); otherwise ``scalar_rgb`` is used (slower).
"""

from __future__ import annotations

import argparse
import glob
import hashlib
import json
import os
import platform
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

DATA = ROOT.parent / "shared" / "data"
PROBES_DIR = DATA / "probes"
HOUSES_DIR = DATA / "models" / "family-houses"
#: house3 was held out while the occlusion was tuned on house1 (2026-12-21) and is in the table since.
MODELS = ("sphere", "torus", "house1", "house3")
QUICK_PROBES = ("forest_slope", "rooitou_park", "studio_small_03")
ALBEDO = 0.5
#: Goals of issue 12 (median, p90) against the path tracer, default settings.
GOALS = {"convex": (0.02, 0.05), "non-convex": (0.03, 0.10)}
MODEL_KIND = {"sphere": "convex", "torus": "non-convex", "house1": "non-convex", "house3": "non-convex"}
CACHE_VERSION = 1


class UserError(Exception):
    """A wrong option or a missing input: one line, exit 2."""


# -- Mitsuba set-up ------------------------------------------------------------------------------


def _find_libllvm() -> str | None:
    for major in range(25, 15, -1):
        for pattern in (f"/usr/lib/x86_64-linux-gnu/libLLVM-{major}.so*", f"/usr/lib/llvm-{major}/lib/libLLVM*.so*",
                        f"/usr/lib64/libLLVM-{major}.so*", f"/usr/lib/aarch64-linux-gnu/libLLVM-{major}.so*"):
            hits = sorted(glob.glob(pattern))
            if hits:
                return hits[0]
    return None


def import_mitsuba(variant: str | None):
    """``(mi, variant)``; llvm_ad_rgb when it works (libLLVM >= 16), else scalar_rgb."""
    if "DRJIT_LIBLLVM_PATH" not in os.environ:
        found = _find_libllvm()
        if found:
            os.environ["DRJIT_LIBLLVM_PATH"] = found
    try:
        import mitsuba as mi
    except ImportError:
        print("bench_reference: mitsuba is not installed (the `reference` extra): "
              ".venv/bin/pip install mitsuba", file=sys.stderr)
        raise SystemExit(2) from None
    tried = [variant] if variant else ["llvm_ad_rgb", "scalar_rgb"]
    errors = []
    for v in tried:
        try:
            mi.set_variant(v)
            if v.startswith("llvm"):
                import drjit as dr

                x = dr.arange(mi.Float, 4) + 1.0
                if float(np.asarray(x).sum()) != 10.0:
                    raise RuntimeError("the LLVM JIT computed a wrong sum")
            return mi, v
        except Exception as exc:  # a JIT variant without a usable libLLVM raises at first use
            errors.append(f"{v}: {exc}".splitlines()[0])
    raise UserError("no usable Mitsuba variant (" + "; ".join(errors) + ")")


def check_envmap_convention(mi) -> dict:
    """Measure Mitsuba's envmap mapping with ``emitter.eval`` on an index image and compare it
    with the roll-by-W/2, rows-at-j/(H−1) model used to build the bitmaps.  Returns the worst
    deviation in texels (0 when the model holds)."""
    h, w = 8, 16
    img = np.zeros((h, w, 3), np.float32)
    jj, ii = np.meshgrid(np.arange(h), np.arange(w), indexing="ij")
    img[..., 0], img[..., 1], img[..., 2] = ii, jj, 1.0
    em = mi.load_dict({"type": "envmap", "bitmap": mi.Bitmap(img)})
    worst = 0.0
    rng = np.random.default_rng(3)
    for _ in range(40):
        theta = rng.uniform(0.05, np.pi - 0.05)
        u_ours = rng.uniform(0.1, 0.4)  # away from Mitsuba's column wrap at u = 0.5 here
        phi = 2 * np.pi * (u_ours - 0.5)
        d = (np.sin(theta) * np.sin(phi), np.cos(theta), -np.sin(theta) * np.cos(phi))
        si = mi.SurfaceInteraction3f()
        si.wi = -mi.Vector3f(*(float(c) for c in d))
        got = np.array(em.eval(si)).reshape(-1)[:3]
        u_mi = (u_ours + 0.5) % 1.0
        col = u_mi * w - 0.5
        row = theta / np.pi * (h - 1)
        worst = max(worst, abs(got[0] - col), abs(got[1] - row))
    return {"worst_texels": float(worst)}


def mitsuba_envmap(latlong: np.ndarray, k: int) -> np.ndarray:
    """Our lat-long ``(H, W, 3)`` as a Mitsuba envmap bitmap ``(kH, kW, 3) float32``: texel (j, i)
    holds the probe pixel containing its direction (columns rolled by W/2; rows at
    θ_j = πj/(kH − 1))."""
    h, w = latlong.shape[:2]
    hh, ww = k * h, k * w
    theta = np.pi * np.arange(hh) / (hh - 1)
    rows = np.clip(np.floor(theta / np.pi * h).astype(np.int64), 0, h - 1)
    u_mi = (np.arange(ww) + 0.5) / ww
    u_ours = (u_mi + 0.5) % 1.0
    cols = np.clip(np.floor(u_ours * w).astype(np.int64), 0, w - 1)
    return np.ascontiguousarray(latlong[rows][:, cols].astype(np.float32))


def write_ply(path: Path, positions: np.ndarray, normals: np.ndarray, faces: np.ndarray) -> None:
    n, m = len(positions), len(faces)
    header = (f"ply\nformat binary_little_endian 1.0\nelement vertex {n}\nproperty float x\nproperty float y\n"
              f"property float z\nproperty float nx\nproperty float ny\nproperty float nz\nelement face {m}\n"
              "property list uchar int vertex_indices\nend_header\n").encode("ascii")
    verts = np.concatenate([positions, normals], axis=1).astype("<f4")
    tri = np.zeros(m, dtype=[("n", "u1"), ("i", "<i4", (3,))])
    tri["n"], tri["i"] = 3, faces.astype(np.int32)
    with open(path, "wb") as f:
        f.write(header)
        f.write(verts.tobytes())
        f.write(tri.tobytes())


# -- scenes ---------------------------------------------------------------------------------------


def build_model(name: str):
    """``(Scene, OrbitCamera)`` for a model name; every part diffuse, albedo 0.5, no texture."""
    import trimesh

    from relightviewer.render.headless import frame_camera
    from relightviewer.scene import Material, Part, Scene

    mat = Material("grey", "diffuse", albedo=(ALBEDO, ALBEDO, ALBEDO))
    if name == "sphere":
        m = trimesh.creation.icosphere(subdivisions=5, radius=1.0)
        v = np.asarray(m.vertices, np.float64)
        n = v / np.linalg.norm(v, axis=1, keepdims=True)
        parts = [Part("sphere", v, n, np.zeros((len(v), 2)), np.asarray(m.faces), mat)]
        azimuth, elevation = 30.0, 15.0
    elif name == "torus":
        major, minor = 1.0, 0.45
        m = trimesh.creation.torus(major_radius=major, minor_radius=minor, major_sections=128, minor_sections=64)
        v = np.asarray(m.vertices, np.float64)
        # exact normals: from the nearest point of the core circle (in the torus's own plane, z = 0)
        core = v.copy()
        core[:, 2] = 0.0
        core *= major / np.linalg.norm(core, axis=1, keepdims=True)
        n = (v - core) / np.linalg.norm(v - core, axis=1, keepdims=True)
        # axis (0, 0, 1) turned to (0, cos 30°, sin 30°): the ring leans back, the camera (elevation
        # 20°) looks through its hole at ~45°, so the inner surface shadows itself
        a = np.radians(-60.0)
        rot = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
        v, n = v @ rot.T, n @ rot.T
        parts = [Part("torus", v, n, np.zeros((len(v), 2)), np.asarray(m.faces), mat)]
        azimuth, elevation = 30.0, 20.0
    elif name in ("house1", "house3"):
        from relightviewer.scene.loading import place_parts

        path = HOUSES_DIR / f"{name}_baked.obj"
        if not path.is_file():
            raise UserError(f"{path}: the shipped house model is missing (../shared/data)")
        # Read with trimesh directly, NOT relightviewer.scene.load_model: its trimesh.load(...,
        # maintain_order=True) keeps one normal per OBJ position (354 for house1) instead of one per
        # corner (886), so the box corners' faces get the normals of other faces (a wall triangle
        # with normals -X, -Y, +X; Mitsuba turns the near-zero interpolated normal into NaN).  The
        # reference measures lighting on the model as the file describes it; placement as load_model.
        m = trimesh.load(path, process=False, force="mesh")
        n = np.asarray(m.vertex_normals, np.float64)
        parts = [Part(name, m.vertices, n / np.linalg.norm(n, axis=1, keepdims=True),
                      np.asarray(m.visual.uv), np.asarray(m.faces), mat)]
        place_parts(parts)
        azimuth, elevation = 30.0, 15.0
    else:
        raise UserError(f"unknown model {name!r}; choose from {', '.join(MODELS)}")
    scene = Scene(name, parts)
    # frame_camera aims at the bounding-box centre and fits the box's diagonal; come closer so the
    # model's own bounding sphere (about that centre) fills the height: ~4x the model pixels per frame
    cam = frame_camera(scene, azimuth, elevation)
    radius = max(float(np.linalg.norm(p.positions - cam.target, axis=1).max()) for p in parts)
    cam.distance = radius / np.sin(np.radians(cam.fov_y) / 2.0) * 1.02
    cam.set_home()
    return scene, cam


def synthetic_axes_probe(h: int = 256) -> np.ndarray:
    """Asymmetric check probe: RGB = 1 + 0.8·(x, y, −z) and a small bright spot off every axis."""
    from relightviewer.probe.layouts import latlong_directions

    d = latlong_directions(h)
    img = 1.0 + 0.8 * np.stack([d[..., 0], d[..., 1], -d[..., 2]], axis=-1)
    spot = np.array([0.5, 0.55, -0.67])
    spot /= np.linalg.norm(spot)
    img[(d @ spot) > np.cos(np.radians(6.0))] += np.array([20.0, 12.0, 4.0])
    return img.astype(np.float32)


def resolve_probes(names: list[str] | None) -> list[Path]:
    if not PROBES_DIR.is_dir():
        raise UserError(f"{PROBES_DIR}: the probe folder is missing (../shared/data)")
    files = sorted(PROBES_DIR.glob("*.hdr")) + sorted(PROBES_DIR.glob("*.exr"))
    if not names:
        return files
    chosen = []
    for name in names:
        hits = [f for f in files if f.stem == name or f.stem.startswith(name)]
        if len(hits) != 1:
            known = ", ".join(f.stem for f in files)
            raise UserError(f"probe {name!r} matches {len(hits)} files in {PROBES_DIR} (have: {known})")
        chosen.append(hits[0])
    return chosen


# -- rendering --------------------------------------------------------------------------------------


def _digest(*items) -> str:
    h = hashlib.sha256()
    for item in items:
        if isinstance(item, np.ndarray):
            h.update(str(item.dtype).encode() + str(item.shape).encode())
            h.update(np.ascontiguousarray(item).tobytes())
        else:
            h.update(json.dumps(item, sort_keys=True, default=str).encode())
        h.update(b"|")
    return h.hexdigest()[:24]


class Reference:
    """Mitsuba renders, cached on disk."""

    def __init__(self, mi, variant: str, cache: Path, env_upsample: int, pass_spp: int, log) -> None:
        self.mi, self.variant, self.cache = mi, variant, cache
        self.env_upsample, self.pass_spp, self.log = env_upsample, pass_spp, log
        self.cache.mkdir(parents=True, exist_ok=True)
        self._tmp = tempfile.TemporaryDirectory(prefix="bench_reference_")
        self._env_cache: dict = {}

    def _envmap(self, key: str, latlong: np.ndarray):
        if key not in self._env_cache:
            self._env_cache.clear()
            bitmap = mitsuba_envmap(latlong, self.env_upsample)
            self._env_cache[key] = self.mi.load_dict({"type": "envmap", "bitmap": self.mi.Bitmap(bitmap)})
        return self._env_cache[key]

    def render(self, probe_key: str, latlong: np.ndarray, scene, camera, width: int, height: int, spp: int,
               seed: int, *, background: bool = False) -> tuple[np.ndarray, float, bool]:
        """``(rgba (H, W, 4) float32, seconds, from_cache)``; ``background``: environment visible
        and no model (the orientation check)."""
        mi = self.mi
        arrays = [] if background else [a for p in scene.parts for a in (p.positions, p.normals, p.indices)]
        cam = {"eye": camera.eye().tolist(), "target": camera.target.tolist(), "fov_y": camera.fov_y}
        integrator = {"type": "path", "max_depth": 2, "hide_emitters": not background}
        # the variant family, not the variant: llvm_ad_rgb, cuda_ad_rgb and scalar_rgb estimate the same image
        key = _digest(CACHE_VERSION, mi.__version__, "rgb", probe_key, self.env_upsample, *arrays, cam, width,
                      height, spp, min(spp, self.pass_spp), seed, integrator, ALBEDO, "box", "multijitter",
                      "twosided-diffuse")
        path = self.cache / f"{key}.npz"
        if path.is_file():
            with np.load(path) as z:
                return z["rgba"], float(z["seconds"]), True
        near, far = camera.near_far()
        sdict = {
            "type": "scene",
            "integrator": integrator,
            "sensor": {
                "type": "perspective", "fov": float(camera.fov_y), "fov_axis": "y",
                "near_clip": float(near), "far_clip": float(far),
                "to_world": mi.ScalarTransform4f().look_at(origin=camera.eye().tolist(),
                                                          target=camera.target.tolist(), up=[0.0, 1.0, 0.0]),
                "film": {"type": "hdrfilm", "width": width, "height": height, "rfilter": {"type": "box"},
                         "pixel_format": "rgba", "sample_border": False},
                "sampler": {"type": "multijitter", "sample_count": min(spp, self.pass_spp)},
            },
            "env": self._envmap(probe_key, latlong),
        }
        if not background:
            bsdf = {"type": "twosided", "material": {"type": "diffuse",
                                                     "reflectance": {"type": "rgb", "value": [ALBEDO] * 3}}}
            for i, p in enumerate(scene.parts):
                ply = Path(self._tmp.name) / f"{key}_{i}.ply"
                write_ply(ply, p.positions, p.normals, p.indices)
                sdict[f"part{i}"] = {"type": "ply", "filename": str(ply), "bsdf": bsdf, "face_normals": False}
        t0 = time.perf_counter()
        mscene = mi.load_dict(sdict)
        acc = np.zeros((height, width, 4), np.float64)
        done, k = 0, 0
        while done < spp:
            n = min(self.pass_spp, spp - done)
            img = mi.render(mscene, spp=n, seed=seed * 100003 + k)
            acc += np.array(img, dtype=np.float64) * n
            done, k = done + n, k + 1
        rgba = (acc / spp).astype(np.float32)
        seconds = time.perf_counter() - t0
        np.savez_compressed(path, rgba=rgba, seconds=seconds)
        return rgba, seconds, False


class Ours:
    """relightviewer's renderer, headless, default settings."""

    def __init__(self, ss: int, overrides: dict | None = None, occlusion_levels: int = 0) -> None:
        from relightviewer.render.headless import create_headless_context

        self.ctx = create_headless_context()
        self.ss = ss
        self.occlusion_levels = occlusion_levels  # as `render --occlusion-levels` hands them on
        self.overrides = dict(overrides or {})  # RenderSettings fields off their defaults (--sun-shadows)

    def render(self, probe, probe_name: str, scene, camera, width: int, height: int, *, background: bool = False):
        """``(rgb (H, W, 3) float32, covered (H, W) bool, seconds, describe)``."""
        from relightviewer.render import RenderSettings
        from relightviewer.render.view import SceneView

        s = self.ss
        view = SceneView(self.ctx)
        try:
            t0 = time.perf_counter()
            view.set_scene(scene)
            view.lighting.set_probe(probe_name, probe)
            if background:
                settings = RenderSettings(show_model=False)
            else:  # the model exactly as by default; the background replaced by a sentinel for the mask
                settings = RenderSettings(show_background=False, background_color=(-1.0, -1.0, -1.0),
                                          **self.overrides)  # fmt: skip
            if settings.occlusion and not background:  # as `render` does: the model occludes its sky
                view.set_occlusion(view.prepare_occlusion(levels=self.occlusion_levels))
            view.render(camera, settings, width * s, height * s)
            hdr = view.read_hdr().astype(np.float64)
            seconds = time.perf_counter() - t0
            describe = view.frame.describe() if view.frame is not None else ""
        finally:
            view.release()
        hit = ~np.all(hdr == -1.0, axis=-1)
        rgb = hdr.reshape(height, s, width, s, 3).mean(axis=(1, 3))
        covered = hit.reshape(height, s, width, s).all(axis=(1, 3))
        return rgb.astype(np.float32), covered, seconds, describe

    def release(self) -> None:
        self.ctx.release()


# -- comparison ---------------------------------------------------------------------------------------


def compare(ours: np.ndarray, ref: np.ndarray, mask: np.ndarray) -> dict:
    o, r = ours[mask].astype(np.float64), ref[mask].astype(np.float64)
    denom = np.maximum(r.sum(axis=1), 1e-12)
    e = np.abs(o - r).sum(axis=1) / denom
    ratio = o.sum(axis=1) / denom - 1.0
    return {"median": float(np.median(e)), "p90": float(np.percentile(e, 90)), "bias": float(np.median(ratio)),
            "pixels": int(mask.sum())}


def masks(covered: np.ndarray, rgba_a: np.ndarray, rgba_b: np.ndarray, erode: int) -> np.ndarray:
    from scipy.ndimage import binary_erosion

    finite = np.isfinite(rgba_a).all(axis=-1) & np.isfinite(rgba_b).all(axis=-1)
    mask = covered & finite & (rgba_a[..., 3] >= 0.999) & (rgba_b[..., 3] >= 0.999)
    if erode > 0:
        mask = binary_erosion(mask, structure=np.ones((3, 3), bool), iterations=erode)
    return mask


def block_mean(img: np.ndarray, b: int) -> np.ndarray:
    """Mean over b×b pixel blocks (``(H, W, ...)`` → ``(H/b, W/b, ...)``; a bool mask → all of the block)."""
    if b == 1:
        return img
    h, w = img.shape[0] // b * b, img.shape[1] // b * b
    x = img[:h, :w].reshape(h // b, b, w // b, b, *img.shape[2:])
    return x.all(axis=(1, 3)) if img.dtype == bool else x.mean(axis=(1, 3))


def seed_noise(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> tuple[float, float]:
    sa, sb = a[mask][:, :3].sum(axis=1).astype(np.float64), b[mask][:, :3].sum(axis=1).astype(np.float64)
    d = np.abs(sa - sb) / np.maximum((sa + sb) / 2.0, 1e-12)
    return float(np.median(d)), float(np.percentile(d, 90))


def renderer_provenance() -> str:
    """Which renderer code ran: the package and shader folders, and the git revision (with the
    number of uncommitted files in relightviewer/ and shaders/) when they are a checkout."""
    import subprocess

    import relightviewer
    from relightviewer.resources import shader_dir

    pkg = Path(relightviewer.__file__).resolve().parent
    text = f"renderer from `{pkg}`, shaders from `{shader_dir()}`"
    try:
        rev = subprocess.run(["git", "-C", str(pkg), "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(pkg.parent), "status", "--porcelain", "--", "relightviewer",
                                "shaders"], capture_output=True, text=True, check=True).stdout.splitlines()
        text += f", git {rev}" + (f" with {len(dirty)} uncommitted files there" if dirty else " (clean)")
    except (OSError, subprocess.CalledProcessError):
        rev = os.environ.get("RELIGHTVIEWER_BENCH_REVISION")
        text += f", a snapshot of {rev}" if rev else " (not a git checkout)"
    return text


def pct(x: float) -> str:
    return f"{100 * x:.1f} %" if abs(x) >= 0.001 else f"{100 * x:.2f} %"


MARKER = "<!-- generated by benchmarks/bench_reference.py: everything below this line is replaced by --write -->"


def check_writable(path: Path) -> None:
    if path.name == "README.md":  # collect.py's page holds reference.md's marker too
        raise UserError(f"{path}: write benchmarks/reference.md and run benchmarks/collect.py instead")
    if path.exists() and MARKER not in path.read_text(encoding="utf-8"):
        raise UserError(f"{path}: exists and has no generated section ({MARKER!r}); not overwriting it")


def write_markdown(path: Path, text: str) -> None:
    """Replace the generated section of ``path`` (the hand-written text above the marker stays)."""
    check_writable(path)
    old = path.read_text(encoding="utf-8") if path.exists() else ""
    keep = old[: old.index(MARKER)] if MARKER in old else ""
    path.write_text(keep + MARKER + "\n\n" + text, encoding="utf-8")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--probes", nargs="+", help="probe stems (or prefixes) in ../shared/data/probes; default all")
    ap.add_argument("--models", nargs="+", help=f"models: {', '.join(MODELS)}; default all of them")
    ap.add_argument("--spp", type=int, help="Mitsuba samples per pixel per seed (default 2048; --quick 1024)")
    ap.add_argument("--size", default=None, help="WxH of the rendered frames (default 128x96; --quick 96x72)")
    ap.add_argument("--block", type=int, default=2,
                    help="compare means over BxB pixel blocks inside the mask (denoises the reference; default 2)")
    ap.add_argument("--ss", type=int, default=None, help="our supersampling per axis (default 4; --quick 2)")
    ap.add_argument("--erode", type=int, default=1, help="mask erosion in pixels (default 1)")
    ap.add_argument("--quick", action="store_true", help="3 probes, 96x72, 1024 spp (a re-measure in minutes)")
    ap.add_argument("--variant", help="Mitsuba variant (default llvm_ad_rgb, else scalar_rgb)")
    ap.add_argument("--env-upsample", type=int, default=2, help="Mitsuba envmap grid / probe grid (default 2)")
    ap.add_argument("--pass-spp", type=int, default=1024, help="spp per Mitsuba pass (bounds its memory; default 1024)")
    ap.add_argument("--cache", type=Path, default=None, help="cache folder for Mitsuba renders")
    ap.add_argument("--sun-shadows", action=argparse.BooleanOptionalAction, default=None,
                    help="ours with sun_shadows on / off (default: the renderer's default, on since 2026-12-21; "
                    "--no-sun-shadows measures what they add)")
    ap.add_argument("--occlusion-levels", type=int, default=None,
                    help="refine the occlusion's directions this many times (0-3; default `relightviewer render`'s, "
                    "relightviewer.commands.render.OCCLUSION_LEVELS_DEFAULT; 2 resolves studio softboxes under eaves)")
    ap.add_argument("--precompute", action="store_true",
                    help="only time the occlusion precompute (compute_occlusion, then the share tables and one "
                    "lighting's shares) for the default building and the shipped houses, at --occlusion-levels")
    ap.add_argument("--repeat", type=int, default=1,
                    help="with --precompute: the best of this many runs (the box is shared: wall times swing)")
    ap.add_argument("--save-images", type=Path, help="write ours/reference/error EXRs into this folder")
    ap.add_argument("--write", type=Path, help="also write the markdown to this file (e.g. benchmarks/reference.md)")
    args = ap.parse_args(argv)
    try:
        return run(args)
    except UserError as exc:
        print(f"bench_reference: {exc}", file=sys.stderr)
        return 2


def time_precompute(levels: int, repeat: int = 1) -> int:
    """Print, per model, the occlusion precompute's time (wall and this process's CPU, both
    cores counted) and rays, and the share tables' set-up and per-lighting time (random
    radiance), at refinement ``levels`` (``--occlusion-levels``); the best of ``repeat`` runs."""
    import relightviewer.lighting.occlusion as occlusion
    from relightviewer.scene import default_scene

    rng = np.random.default_rng(0)
    occlusion.compute_occlusion(build_model("house1")[0].parts[:1], max_edge=1e9)  # imports, Embree
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    print(f"load average {load}; best of {repeat}; wall / process CPU seconds")
    print()
    print(f"| model (levels {levels}) | precompute wall / CPU s | vertices | rays | share tables wall / CPU s "
          "| a lighting ms |")
    print("|---|---|---|---|---|---|")
    for name in ("default", "house1", "house3"):
        parts = default_scene().parts if name == "default" else build_model(name)[0].parts
        best = np.full(5, np.inf)
        for _ in range(max(1, repeat)):
            t0, c0 = time.perf_counter(), time.process_time()
            occ = occlusion.compute_occlusion(parts, levels=levels)
            t1, c1 = time.perf_counter(), time.process_time()
            shares = [occlusion.OpenShares(t) for t in occ.parts.values()]
            t2, c2 = time.perf_counter(), time.process_time()
            for s, t in zip(shares, occ.parts.values()):
                s(rng.random((occlusion.direction_levels(t.rays, t.levels).fine, 3)))
            t3 = time.perf_counter()
            best = np.minimum(best, [t1 - t0, c1 - c0, t2 - t1, c2 - c1, t3 - t2])
        vertices = sum(len(t.positions) for t in occ.parts.values())
        rays = f"{occ.rays / 1e6:.2f}M"
        print(f"| {name} | {best[0]:.2f} / {best[1]:.2f} | {vertices} | {rays} | {best[2]:.2f} / {best[3]:.2f} "
              f"| {1e3 * best[4]:.0f} |", flush=True)
    return 0


def run(args) -> int:
    quick = args.quick
    spp = args.spp or (1024 if quick else 2048)
    size = args.size or ("96x72" if quick else "128x96")
    ss = args.ss or (2 if quick else 4)
    try:
        width, height = (int(v) for v in size.lower().split("x"))
    except ValueError:
        raise UserError(f"--size must be WIDTHxHEIGHT, got {size!r}") from None
    if not (8 <= width <= 4096 and 8 <= height <= 4096) or spp < 1 or not 1 <= ss <= 8 or args.erode < 0:
        raise UserError("need 8 <= size <= 4096, --spp >= 1, 1 <= --ss <= 8, --erode >= 0")
    if args.env_upsample < 1 or args.pass_spp < 1 or not 1 <= args.block <= 8:
        raise UserError("--env-upsample and --pass-spp must be >= 1, --block 1 … 8")
    blk = args.block
    probes = resolve_probes(args.probes or (list(QUICK_PROBES) if quick else None))
    models = args.models or list(MODELS)
    for m in models:
        if m not in MODEL_KIND:
            raise UserError(f"unknown model {m!r}; choose from {', '.join(MODEL_KIND)}")
    cache = args.cache or Path(os.environ.get("RELIGHTVIEWER_REFERENCE_CACHE",
                                              Path.home() / ".cache" / "relightviewer" / "bench_reference"))
    if cache.resolve().is_relative_to(ROOT):
        raise UserError(f"{cache}: keep the cache outside the repository")

    if args.occlusion_levels is not None and not 0 <= args.occlusion_levels <= 3:
        raise UserError(f"--occlusion-levels must be 0 ... 3, got {args.occlusion_levels}")
    if args.repeat < 1:
        raise UserError(f"--repeat must be >= 1, got {args.repeat}")
    from relightviewer.commands.render import OCCLUSION_LEVELS_DEFAULT

    # the CLI's default (the goals are for default settings), as `relightviewer render` uses it
    levels = OCCLUSION_LEVELS_DEFAULT if args.occlusion_levels is None else args.occlusion_levels
    if args.precompute:
        return time_precompute(levels, args.repeat)
    if args.write:
        check_writable(args.write)  # before an hour of rendering
    mi, variant = import_mitsuba(args.variant)
    from relightviewer.imageio import read_image, write_image

    def log(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    out: list[str] = []
    conv = check_envmap_convention(mi)
    if conv["worst_texels"] > 1e-3:
        raise UserError(f"Mitsuba's envmap mapping differs from the model this script uses "
                        f"(worst {conv['worst_texels']:.3f} texels): fix mitsuba_envmap first")
    ref = Reference(mi, variant, cache, args.env_upsample, args.pass_spp, log)
    ours = Ours(ss, None if args.sun_shadows is None else {"sun_shadows": bool(args.sun_shadows)}, levels)
    models_built = {m: build_model(m) for m in models}
    cmd = "python benchmarks/bench_reference.py " + " ".join(sys.argv[1:])
    out.append("## Reference: relightviewer against Mitsuba 3 (direct lighting, albedo 0.5, no ground)\n")
    out.append(f"`{cmd.strip()}`, {datetime.now(UTC):%Y-%m-%d}, {platform.node() or 'dev box'} "
               f"({os.cpu_count()} cores), Mitsuba {mi.__version__} `{variant}`, {width}×{height}, "
               f"{spp} spp × 2 seeds (multijitter, passes of {min(spp, args.pass_spp)}), "
               f"ours at {ss}×{ss} supersampling, mask eroded {args.erode} px, "
               f"statistics over {blk}×{blk}-pixel block means, "
               f"envmap grid ×{args.env_upsample}.\n")
    out.append(renderer_provenance() + ".\n")
    out.append(f"Mitsuba's envmap mapping measured with `emitter.eval`: the roll-by-W/2, rows-at-j/(H−1) model "
               f"holds to {conv['worst_texels']:.1e} texels.\n")

    # -- orientation and scale check on a synthetic asymmetric probe
    axes = synthetic_axes_probe()
    axes_key = "synthetic-axes:" + _digest(axes)
    sphere_scene, sphere_cam = models_built.get("sphere") or build_model("sphere")
    rows = []
    bg_ours, _, _, _ = ours.render(axes, "axes", sphere_scene, sphere_cam, width, height, background=True)
    bg_ref, t_bg, _ = ref.render(axes_key, axes, sphere_scene, sphere_cam, width, height, 64, 1, background=True)
    allpix = np.ones((height, width), bool)
    c = compare(bg_ours, bg_ref[..., :3], allpix)
    rows.append(("background only (environment visible)", c))
    mirrored = compare(bg_ours[:, ::-1], bg_ref[..., :3], allpix)
    rolled = compare(np.roll(bg_ours, width // 2, axis=1), bg_ref[..., :3], allpix)
    flipped = compare(bg_ours[::-1], bg_ref[..., :3], allpix)
    check_spp = min(spp, 1024)
    ra, _, _ = ref.render(axes_key, axes, sphere_scene, sphere_cam, width, height, check_spp, 1)
    rb, _, _ = ref.render(axes_key, axes, sphere_scene, sphere_cam, width, height, check_spp, 2)
    o, cov, _, _ = ours.render(axes, "axes", sphere_scene, sphere_cam, width, height)
    m = block_mean(masks(cov, ra, rb, args.erode), blk)
    rows.append(("sphere lit by it", compare(block_mean(o, blk), block_mean((ra[..., :3] + rb[..., :3]) / 2, blk), m)))
    const = np.ones((64, 128, 3), np.float32)
    fa, _, _ = ref.render("const-1", const, sphere_scene, sphere_cam, width, height, check_spp, 1)
    fo, fcov, _, _ = ours.render(const, "const", sphere_scene, sphere_cam, width, height)
    fm = block_mean(masks(fcov, fa, fa, args.erode), blk)
    fo, fa = block_mean(fo, blk), block_mean(fa, blk)
    rows.append(("white furnace (L = 1; both should be 0.5)", compare(fo, fa[..., :3], fm)))
    out.append("### Orientation and scale check (synthetic probe: RGB = 1 + 0.8·(x, y, −z), a spot off every axis)\n")
    out.append("| check | median | p90 | bias |\n|---|---|---|---|")
    for label, c in rows:
        out.append(f"| {label} | {pct(c['median'])} | {pct(c['p90'])} | {pct(c['bias'])} |")
    f_ours, f_ref = float(np.median(fo[fm].mean(axis=1))), float(np.median(fa[..., :3][fm].mean(axis=1)))
    out.append(f"\nThe same background mirrored left-right: median {pct(mirrored['median'])}; rolled by half a turn: "
               f"{pct(rolled['median'])}; upside down: {pct(flipped['median'])} (a wrong convention would show as "
               f"these).  Furnace: ours "
               f"{f_ours:.5f}, Mitsuba {f_ref:.5f}.\n")
    orientation_ok = all(c["median"] < 0.02 for _, c in rows)
    if not orientation_ok:
        out.append("**ORIENTATION OR SCALE MISMATCH** — the table below is not meaningful until it is fixed.\n")
    log("\n".join(out))

    # -- the table
    results = []
    header = ("| probe | model | median | p90 | bias | goal (med / p90) | blocks | ref noise (med / p90) "
              "| Mitsuba s/seed | ours s | our diffuse light |")
    table = [header, "|" + "---|" * (header.count("|") - 1)]
    for probe_path in probes:
        latlong = read_image(probe_path)
        pkey = probe_path.name + ":" + hashlib.sha256(probe_path.read_bytes()).hexdigest()[:16]
        for model in models:
            scene, cam = models_built[model]
            a, ta, ca = ref.render(pkey, latlong, scene, cam, width, height, spp, 1)
            b, tb, cb = ref.render(pkey, latlong, scene, cam, width, height, spp, 2)
            o, cov, t_ours, describe = ours.render(probe_path, probe_path.stem, scene, cam, width, height)
            mask = masks(cov, a, b, args.erode)
            r = (a[..., :3] + b[..., :3]) / 2.0
            mb = block_mean(mask, blk)
            c = compare(block_mean(o, blk), block_mean(r, blk), mb)
            n_med, n_p90 = seed_noise(block_mean(a, blk), block_mean(b, blk), mb)
            kind = MODEL_KIND[model]
            gm, gp = GOALS[kind]
            met = c["median"] <= gm and c["p90"] <= gp
            results.append({"probe": probe_path.stem, "model": model, **c, "met": met})
            cached = " (cached)" if ca and cb else ""
            line = (f"| {probe_path.stem} | {model} | {pct(c['median'])} | {pct(c['p90'])} | {pct(c['bias'])} | "
                    f"{pct(gm)} / {pct(gp)} {'met' if met else '**missed**'} | {c['pixels']} | "
                    f"{pct(n_med)} / {pct(n_p90)} | {(ta + tb) / 2:.1f}{cached} | {t_ours:.2f} | {describe} |")
            table.append(line)
            log(line)
            if args.save_images:
                args.save_images.mkdir(parents=True, exist_ok=True)
                stem = f"{probe_path.stem}_{model}"
                write_image(args.save_images / f"{stem}_ours.exr", o)
                write_image(args.save_images / f"{stem}_mitsuba.exr", r.astype(np.float32))
                err = np.zeros((height, width, 3), np.float32)
                err[mask] = (np.abs(o - r).sum(axis=-1) / np.maximum(r.sum(axis=-1), 1e-12))[mask][:, None]
                write_image(args.save_images / f"{stem}_relerr.exr", err)
    ours.release()
    shadows = {None: "", True: ", sun shadows on", False: ", sun shadows off"}[args.sun_shadows]
    shadows += f", occlusion refined {levels} levels" if levels else ", occlusion not refined (levels 0)"
    if args.occlusion_levels is None:
        shadows += " as `relightviewer render` by default"
    out.append("### Per probe and model (our default settings" + shadows + ")\n")
    out.extend(table)
    met = sum(r["met"] for r in results)
    worst = {k: max((r for r in results if MODEL_KIND[r["model"]] == k), key=lambda r: r["p90"], default=None)
             for k in GOALS}
    summary = [f"\n{met} of {len(results)} rows meet the issue's goal."]
    for k, r in worst.items():
        if r is not None:
            summary.append(f"Worst {k} p90: {r['probe']} / {r['model']} {pct(r['p90'])} (median {pct(r['median'])}).")
    out.append(" ".join(summary) + "\n")
    text = "\n".join(out) + "\n"
    print(text)
    if args.write:
        write_markdown(args.write, text)
    return 0 if orientation_ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
