"""Procedural model of a College-8-like residence hall: a flat-roofed multi-storey block.

The block is ``n_bays_long × bay`` metres along X and ``n_bays_end × bay`` along Z, centred on
the origin and standing on y = 0 (+Y up; south = +Z, east = +X).  Each of the four facades is a
flat wall with rows of windows (one per bay and storey) and doors on the ground floor; the
openings are recessed by ``reveal_depth`` (real window reveals: four side faces and a glass or
door panel at the back) and every window has a protruding sill (a closed box).  The long
facades (south, north) share one layout and one texture space, the end facades (east, west)
another: on every facade ``u`` runs 0 → 1 from left to right as seen from outside and ``v``
0 → 1 from the ground to the top of the parapet (planar projection, so reveals and sills
take the texture at the facade position they stand on).

Meshes are conforming: the facade planes, reveals and panels are cut on one tensor grid of
break lines shared by all facades, the roof and the floor, so walls + panels + roof + floor
form one closed, outward-oriented surface (``watertight`` in trimesh's sense after merging
vertices), and each sill is a closed box of its own.

Facade-local coordinates: ``s`` along the wall (metres from the left corner, seen from
outside), ``t`` up (metres), ``n`` outward (metres in front of the wall plane).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from relightviewer.errors import InputError

__all__ = [
    "BuildingSpec",
    "Opening",
    "FacadeLayout",
    "Facade",
    "Mesh",
    "facade_layout",
    "facades",
    "building_meshes",
    "ground_mesh",
    "floor_mesh",
    "write_obj",
    "obj_text",
]


@dataclass(frozen=True)
class BuildingSpec:
    """Dimensions of the residence hall (metres)."""

    bay: float = 3.0
    n_bays_long: int = 12
    n_bays_end: int = 4
    storeys: int = 4
    storey_height: float = 3.0
    parapet: float = 0.6
    window_width: float = 1.6
    window_height: float = 1.5
    window_sill_height: float = 0.9  # above the storey's floor
    door_width: float = 1.3
    door_height: float = 2.3
    door_threshold: float = 0.1  # step below the door, keeps the recess floor off the ground
    long_door_bays: tuple = (5, 6)  # symmetric about the middle of the facade
    end_door_bays: tuple = (1, 2)
    reveal_depth: float = 0.25
    sill_projection: float = 0.08
    sill_thickness: float = 0.06
    sill_overhang: float = 0.06
    ground_size: float = 120.0

    @property
    def length(self) -> float:
        return self.bay * self.n_bays_long

    @property
    def depth(self) -> float:
        return self.bay * self.n_bays_end

    @property
    def height(self) -> float:
        return self.storeys * self.storey_height + self.parapet


@dataclass(frozen=True)
class Opening:
    """A rectangular opening ``[s0, s1] × [t0, t1]`` on a facade; ``kind`` is "window" or "door"."""

    s0: float
    s1: float
    t0: float
    t1: float
    kind: str


@dataclass(frozen=True)
class FacadeLayout:
    """One facade type: its size, openings and the texture set its parts use."""

    name: str
    length: float
    height: float
    openings: tuple
    texture_set: str

    def sills(self, spec: BuildingSpec) -> list[tuple[float, float, float, float]]:
        """Sill rectangles ``(s0, s1, t0, t1)`` on the facade plane (windows only)."""
        o, th = spec.sill_overhang, spec.sill_thickness
        return [(w.s0 - o, w.s1 + o, w.t0 - th, w.t0) for w in self.openings if w.kind == "window"]


def facade_layout(kind: str, spec: BuildingSpec = BuildingSpec()) -> FacadeLayout:
    """The layout of the ``"long"`` (south/north) or ``"end"`` (east/west) facades."""
    if kind == "long":
        n, doors, texture_set = spec.n_bays_long, spec.long_door_bays, "wall"
    elif kind == "end":
        n, doors, texture_set = spec.n_bays_end, spec.end_door_bays, "end_wall"
    else:
        raise InputError(f"facade kind must be 'long' or 'end', not {kind!r}")
    openings = []
    for storey in range(spec.storeys):
        floor = storey * spec.storey_height
        for b in range(n):
            centre = (b + 0.5) * spec.bay
            if storey == 0 and b in doors:
                w, t0, t1, what = spec.door_width, spec.door_threshold, spec.door_height, "door"
            else:
                w = spec.window_width
                t0 = floor + spec.window_sill_height
                t1, what = t0 + spec.window_height, "window"
            openings.append(Opening(centre - w / 2, centre + w / 2, t0, t1, what))
    return FacadeLayout(kind, n * spec.bay, spec.height, tuple(openings), texture_set)


@dataclass(frozen=True)
class Facade:
    """A facade placed in the world: ``p = origin + s·axis_s + t·Y + n·normal``."""

    name: str
    layout: FacadeLayout
    origin: np.ndarray
    axis_s: np.ndarray
    normal: np.ndarray

    def to_world(self, s, t, n) -> np.ndarray:
        s, t, n = (np.asarray(a, dtype=np.float64) for a in (s, t, n))
        return (
            self.origin
            + s[..., None] * self.axis_s
            + t[..., None] * np.array([0.0, 1.0, 0.0])
            + n[..., None] * self.normal
        )

    def to_local(self, d: np.ndarray) -> np.ndarray:
        """World directions ``(..., 3)`` → facade-local ``(s, t, n)`` components."""
        basis = np.stack([self.axis_s, np.array([0.0, 1.0, 0.0]), self.normal])
        return np.asarray(d, dtype=np.float64) @ basis.T


def facades(spec: BuildingSpec = BuildingSpec()) -> list[Facade]:
    """The four facades, south, east, north, west, with outward normals ``axis_s × Y``."""
    L2, D2 = spec.length / 2, spec.depth / 2
    long, end = facade_layout("long", spec), facade_layout("end", spec)
    a = np.array
    return [
        Facade("south", long, a([-L2, 0.0, D2]), a([1.0, 0.0, 0.0]), a([0.0, 0.0, 1.0])),
        Facade("east", end, a([L2, 0.0, D2]), a([0.0, 0.0, -1.0]), a([1.0, 0.0, 0.0])),
        Facade("north", long, a([L2, 0.0, -D2]), a([-1.0, 0.0, 0.0]), a([0.0, 0.0, -1.0])),
        Facade("west", end, a([-L2, 0.0, -D2]), a([0.0, 0.0, 1.0]), a([-1.0, 0.0, 0.0])),
    ]


@dataclass
class Mesh:
    """Triangle mesh with per-corner attributes (flat shading, no shared normals).

    ``positions (N, 3)``, ``normals (N, 3)``, ``uvs (N, 2)`` float64 and ``faces (M, 3)`` int,
    counter-clockwise seen from the side the normal points to.
    """

    positions: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    normals: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    uvs: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    faces: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), dtype=np.int64))

    @staticmethod
    def concatenate(meshes: list[Mesh]) -> Mesh:
        out = Mesh()
        pos, nor, uv, fac = [], [], [], []
        base = 0
        for m in meshes:
            pos.append(m.positions)
            nor.append(m.normals)
            uv.append(m.uvs)
            fac.append(m.faces + base)
            base += len(m.positions)
        if meshes:
            out = Mesh(np.concatenate(pos), np.concatenate(nor), np.concatenate(uv), np.concatenate(fac))
        return out


class _QuadSink:
    """Collects quads ``(4, 3)`` with a wanted normal; orders each CCW about that normal."""

    def __init__(self) -> None:
        self.quads: list[np.ndarray] = []
        self.normals: list[np.ndarray] = []
        self.uvs: list[np.ndarray] = []

    def add(self, corners: np.ndarray, normal: np.ndarray, uvs: np.ndarray) -> None:
        corners = np.asarray(corners, dtype=np.float64)
        cross = np.cross(corners[1] - corners[0], corners[2] - corners[0])
        if np.dot(cross, normal) < 0:
            corners, uvs = corners[::-1], uvs[::-1]
        self.quads.append(corners)
        self.normals.append(np.asarray(normal, dtype=np.float64))
        self.uvs.append(np.asarray(uvs, dtype=np.float64))

    def mesh(self) -> Mesh:
        if not self.quads:
            return Mesh()
        q = np.stack(self.quads)  # (Q, 4, 3)
        n = np.repeat(np.stack(self.normals)[:, None, :], 4, axis=1)
        uv = np.stack(self.uvs)
        count = len(q)
        base = 4 * np.arange(count)[:, None]
        faces = np.concatenate([base + np.array([0, 1, 2]), base + np.array([0, 2, 3])], axis=0)
        order = np.argsort(np.concatenate([np.arange(count), np.arange(count)]), kind="stable")
        return Mesh(q.reshape(-1, 3), n.reshape(-1, 3), uv.reshape(-1, 2), faces[order])


def _breaks(values, lo: float, hi: float) -> np.ndarray:
    v = np.unique(np.round(np.concatenate([[lo, hi], np.asarray(values, dtype=np.float64)]), 9))
    return v[(v >= lo) & (v <= hi)]


def _grid(spec: BuildingSpec) -> dict:
    """Shared break lines: t for all facades, s per layout (symmetrised so mirrors conform)."""
    t_all = []
    s_breaks = {}
    for kind in ("long", "end"):
        lay = facade_layout(kind, spec)
        s = [v for o in lay.openings for v in (o.s0, o.s1)]
        s = s + [lay.length - v for v in s]
        s_breaks[kind] = _breaks(s, 0.0, lay.length)
        t_all += [v for o in lay.openings for v in (o.t0, o.t1)]
    return {"t": _breaks(t_all, 0.0, spec.height), "s": s_breaks}


def _facade_parts(facade: Facade, spec: BuildingSpec, grid: dict) -> dict[str, _QuadSink]:
    lay = facade.layout
    sb, tb = grid["s"][lay.name], grid["t"]
    Lw, H, d = lay.length, lay.height, spec.reveal_depth
    sinks = {"wall": _QuadSink(), "glass": _QuadSink(), "sill": _QuadSink()}
    N, S, Y = facade.normal, facade.axis_s, np.array([0.0, 1.0, 0.0])

    def uv(s, t):
        return np.stack([np.asarray(s, dtype=np.float64) / Lw, np.asarray(t, dtype=np.float64) / H], axis=-1)

    def opening_at(sc, tc):
        for o in lay.openings:
            if o.s0 < sc < o.s1 and o.t0 < tc < o.t1:
                return o
        return None

    # Facade plane and panels at the back of the openings, cell by cell on the shared grid.
    for i in range(len(sb) - 1):
        for j in range(len(tb) - 1):
            s = np.array([sb[i], sb[i + 1], sb[i + 1], sb[i]])
            t = np.array([tb[j], tb[j], tb[j + 1], tb[j + 1]])
            o = opening_at(0.5 * (s[0] + s[1]), 0.5 * (t[0] + t[2]))
            if o is None:
                sinks["wall"].add(facade.to_world(s, t, np.zeros(4)), N, uv(s, t))
            else:
                sink = sinks["glass"] if o.kind == "window" else sinks["wall"]
                sink.add(facade.to_world(s, t, np.full(4, -d)), N, uv(s, t))
    # Reveals: four side faces per opening, split at the grid breaks along their edges.
    for o in lay.openings:
        ts = tb[(tb >= o.t0 - 1e-9) & (tb <= o.t1 + 1e-9)]
        ss = sb[(sb >= o.s0 - 1e-9) & (sb <= o.s1 + 1e-9)]
        for s_edge, normal in ((o.s0, S), (o.s1, -S)):
            for a, b in zip(ts[:-1], ts[1:]):
                s = np.full(4, s_edge)
                t = np.array([a, b, b, a])
                n = np.array([0.0, 0.0, -d, -d])
                sinks["wall"].add(facade.to_world(s, t, n), normal, uv(s, t))
        for t_edge, normal in ((o.t0, Y), (o.t1, -Y)):
            for a, b in zip(ss[:-1], ss[1:]):
                s = np.array([a, b, b, a])
                t = np.full(4, t_edge)
                n = np.array([0.0, 0.0, -d, -d])
                sinks["wall"].add(facade.to_world(s, t, n), normal, uv(s, t))
    # Sills: closed boxes standing on the facade plane.
    p = spec.sill_projection
    for s0, s1, t0, t1 in lay.sills(spec):
        _box(sinks["sill"], facade, (s0, s1), (t0, t1), (0.0, p), uv)
    return sinks


def _box(sink: _QuadSink, facade: Facade, sr, tr, nr, uv) -> None:
    """Six outward faces of the facade-aligned box ``sr × tr × nr``."""
    S, N, Y = facade.axis_s, facade.normal, np.array([0.0, 1.0, 0.0])
    (s0, s1), (t0, t1), (n0, n1) = sr, tr, nr
    faces = [
        (np.array([s0, s1, s1, s0]), np.array([t0, t0, t1, t1]), np.full(4, n1), N),
        (np.array([s0, s1, s1, s0]), np.array([t0, t0, t1, t1]), np.full(4, n0), -N),
        (np.array([s0, s1, s1, s0]), np.full(4, t1), np.array([n0, n0, n1, n1]), Y),
        (np.array([s0, s1, s1, s0]), np.full(4, t0), np.array([n0, n0, n1, n1]), -Y),
        (np.full(4, s0), np.array([t0, t1, t1, t0]), np.array([n0, n0, n1, n1]), -S),
        (np.full(4, s1), np.array([t0, t1, t1, t0]), np.array([n0, n0, n1, n1]), S),
    ]
    for s, t, n, normal in faces:
        sink.add(facade.to_world(s, t, n), normal, uv(s, t))


def _horizontal(spec: BuildingSpec, grid: dict, y: float, up: bool) -> Mesh:
    """Roof (``up``) or floor on the shared grid; uv = (x, north) over the footprint."""
    L, D = spec.length, spec.depth
    xs = grid["s"]["long"] - L / 2  # symmetric, so south and north facades agree
    zs = grid["s"]["end"] - D / 2
    sink = _QuadSink()
    normal = np.array([0.0, 1.0 if up else -1.0, 0.0])
    for i in range(len(xs) - 1):
        for j in range(len(zs) - 1):
            x = np.array([xs[i], xs[i + 1], xs[i + 1], xs[i]])
            z = np.array([zs[j], zs[j], zs[j + 1], zs[j + 1]])
            corners = np.stack([x, np.full(4, y), z], axis=-1)
            uvs = np.stack([(x + L / 2) / L, (D / 2 - z) / D], axis=-1)
            sink.add(corners, normal, uvs)
    return sink.mesh()


def floor_mesh(spec: BuildingSpec = BuildingSpec()) -> Mesh:
    """The building's underside at y = 0 (not drawn; closes the solid for checks)."""
    return _horizontal(spec, _grid(spec), 0.0, up=False)


def ground_mesh(spec: BuildingSpec = BuildingSpec(), cells: int = 8) -> Mesh:
    """Square ground plane of side ``spec.ground_size`` at y = 0; uv = (east, north) / size."""
    g = spec.ground_size
    edges = np.linspace(-g / 2, g / 2, cells + 1)
    sink = _QuadSink()
    up = np.array([0.0, 1.0, 0.0])
    for i in range(cells):
        for j in range(cells):
            x = np.array([edges[i], edges[i + 1], edges[i + 1], edges[i]])
            z = np.array([edges[j], edges[j], edges[j + 1], edges[j + 1]])
            corners = np.stack([x, np.zeros(4), z], axis=-1)
            sink.add(corners, up, np.stack([(x + g / 2) / g, (g / 2 - z) / g], axis=-1))
    return sink.mesh()


def building_meshes(spec: BuildingSpec = BuildingSpec()) -> dict[str, Mesh]:
    """All drawn parts: ``walls``, ``windows`` (long facades), ``end_walls``, ``end_windows``,
    ``roof`` and ``ground``.  The wall parts include reveals, door panels and sills."""
    grid = _grid(spec)
    parts: dict[str, list[Mesh]] = {"walls": [], "windows": [], "end_walls": [], "end_windows": []}
    for f in facades(spec):
        sinks = _facade_parts(f, spec, grid)
        prefix = "" if f.layout.name == "long" else "end_"
        parts[prefix + "walls"] += [sinks["wall"].mesh(), sinks["sill"].mesh()]
        parts[prefix + "windows"].append(sinks["glass"].mesh())
    out = {k: Mesh.concatenate(v) for k, v in parts.items()}
    out["roof"] = _horizontal(spec, grid, spec.height, up=True)
    out["ground"] = ground_mesh(spec)
    return out


def obj_text(mesh: Mesh, name: str = "mesh") -> str:
    """Wavefront OBJ text with ``v``, ``vt``, ``vn`` and ``f v/vt/vn`` lines (1-based)."""
    lines = [f"# relightviewer procedural mesh: {name}", f"o {name}"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in mesh.positions]
    lines += [f"vt {u:.6f} {v:.6f}" for u, v in mesh.uvs]
    lines += [f"vn {x:.6f} {y:.6f} {z:.6f}" for x, y, z in mesh.normals]
    lines += [f"f {a}/{a}/{a} {b}/{b}/{b} {c}/{c}/{c}" for a, b, c in mesh.faces + 1]
    return "\n".join(lines).replace("-0.000000", "0.000000") + "\n"


def write_obj(path, mesh: Mesh, name: str | None = None) -> None:
    """Write ``mesh`` as OBJ atomically."""
    from relightviewer.imageio import atomic_write_bytes

    path = Path(path)
    atomic_write_bytes(path, obj_text(mesh, name or path.stem).encode("ascii"))
