"""Wall geometries (plane, rectangle, cylinder, cone frustum, disk with rim, STL mesh) and the
wall handle that carries kinematics and the recorded force and torque.

Geometry is given in metres in the world frame at time zero.  Each geometry becomes one or
more elements of the kernel's element table (see :mod:`dem.kernels.walls`).
"""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dem.errors import DemInputError
from dem.kernels import walls as kw


def _vec(name, v, what):
    a = np.asarray(v, dtype=float).reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise DemInputError(f"{what}: {name} must be three finite numbers, got {v!r}")
    return a


def _unit(name, v, what):
    a = _vec(name, v, what)
    n = np.linalg.norm(a)
    if n == 0:
        raise DemInputError(f"{what}: {name} must not be the zero vector")
    return a / n


def _positive(name, v, what, allow_zero=False):
    x = float(v)
    if not (math.isfinite(x) and (x >= 0 if allow_zero else x > 0)):
        raise DemInputError(f"{what}: {name} = {v!r} must be {'>= 0' if allow_zero else '> 0'}")
    return x


def _row(etype, *parts):
    p = np.zeros(kw.N_PARAMS)
    flat = np.concatenate([np.atleast_1d(np.asarray(x, dtype=float)) for x in parts])
    p[: flat.size] = flat
    return etype, p


def _perp(n):
    a = np.array([1.0, 0, 0]) if abs(n[0]) < 0.9 else np.array([0, 1.0, 0])
    u = np.cross(n, a)
    return u / np.linalg.norm(u)


class Geometry:
    """Base of wall geometries: elements() -> list of (type code, 16 parameters)."""

    kind = "geometry"

    def elements(self) -> list[tuple[int, np.ndarray]]:
        raise NotImplementedError

    def reference_point(self) -> np.ndarray:
        """Point the wall torque is taken about (m), moving with the wall."""
        raise NotImplementedError

    def extent(self) -> float:
        """Largest distance of a surface point from the reference point (m)."""
        raise NotImplementedError


@dataclass
class Plane(Geometry):
    """Infinite plane through `point` with unit `normal`; particles stay on the normal's side."""

    point: tuple = (0.0, 0.0, 0.0)
    normal: tuple = (0.0, 0.0, 1.0)
    kind = "plane"

    def __post_init__(self):
        self.point = _vec("point", self.point, "Plane")
        self.normal = _unit("normal", self.normal, "Plane")

    def elements(self):
        return [_row(kw.PLANE, self.point, self.normal)]

    def reference_point(self):
        return self.point.copy()

    def extent(self):
        return 1e3   # a rotating infinite plane: any particle may be swept


@dataclass
class Rectangle(Geometry):
    """Finite rectangle: centre, unit normal, edge direction `u` (in-plane), lengths (m)."""

    center: tuple = (0.0, 0.0, 0.0)
    normal: tuple = (0.0, 0.0, 1.0)
    u: tuple | None = None
    length_u: float = 1.0
    length_v: float = 1.0
    kind = "rectangle"

    def __post_init__(self):
        what = "Rectangle"
        self.center = _vec("center", self.center, what)
        self.normal = _unit("normal", self.normal, what)
        u = _perp(self.normal) if self.u is None else _vec("u", self.u, what)
        u = u - np.dot(u, self.normal) * self.normal
        if np.linalg.norm(u) < 1e-12:
            raise DemInputError("Rectangle: u must not be parallel to the normal")
        self.u = u / np.linalg.norm(u)
        self.v = np.cross(self.normal, self.u)
        self.length_u = _positive("length_u", self.length_u, what)
        self.length_v = _positive("length_v", self.length_v, what)

    def elements(self):
        return [_row(kw.RECT, self.center, self.u, self.v, 0.5 * self.length_u,
                     0.5 * self.length_v, self.normal)]

    def reference_point(self):
        return self.center.copy()

    def extent(self):
        return 0.5 * math.hypot(self.length_u, self.length_v)


@dataclass
class Cylinder(Geometry):
    """Lateral surface of a cylinder: axis from `base` along `axis`, `radius`, `height` (m).

    The surface is a thin shell touched from both sides (a tube), so it serves as an inner
    wall (a container) and an outer wall (a post) at once; the open ends have rims.
    """

    radius: float = 0.025
    height: float = 0.15
    base: tuple = (0.0, 0.0, 0.0)
    axis: tuple = (0.0, 0.0, 1.0)
    kind = "cylinder"

    def __post_init__(self):
        what = "Cylinder"
        self.radius = _positive("radius", self.radius, what)
        self.height = _positive("height", self.height, what) if math.isfinite(float(self.height)) else math.inf
        self.base = _vec("base", self.base, what)
        self.axis = _unit("axis", self.axis, what)

    def elements(self):
        h = self.height if math.isfinite(self.height) else 1e30
        return [_row(kw.CYLINDER, self.base, self.axis, self.radius, 0.0, h)]

    def reference_point(self):
        return self.base.copy()

    def extent(self):
        return math.hypot(self.radius, self.height if math.isfinite(self.height) else 1e3)


@dataclass
class Cone(Geometry):
    """Cone frustum (a funnel): radius `radius_bottom` at `base`, `radius_top` at `height`
    along `axis` (m).  Thin shell, both sides."""

    radius_bottom: float = 0.005
    radius_top: float = 0.05
    height: float = 0.05
    base: tuple = (0.0, 0.0, 0.0)
    axis: tuple = (0.0, 0.0, 1.0)
    kind = "cone"

    def __post_init__(self):
        what = "Cone"
        self.radius_bottom = _positive("radius_bottom", self.radius_bottom, what, allow_zero=True)
        self.radius_top = _positive("radius_top", self.radius_top, what, allow_zero=True)
        if self.radius_bottom == 0 and self.radius_top == 0:
            raise DemInputError("Cone: radius_bottom and radius_top cannot both be 0")
        self.height = _positive("height", self.height, what)
        self.base = _vec("base", self.base, what)
        self.axis = _unit("axis", self.axis, what)

    def elements(self):
        return [_row(kw.CONE, self.base, self.axis, self.radius_bottom, self.radius_top, 0.0,
                     self.height)]

    def reference_point(self):
        return self.base.copy()

    def extent(self):
        return math.hypot(max(self.radius_bottom, self.radius_top), self.height)


@dataclass
class Disk(Geometry):
    """Flat disk of `radius` at `center` with unit `normal`, optionally a rim (a cylinder of
    the same radius and height `rim_height` on the normal's side) and a central hole."""

    radius: float = 0.031
    center: tuple = (0.0, 0.0, 0.0)
    normal: tuple = (0.0, 0.0, 1.0)
    rim_height: float = 0.0
    hole_radius: float = 0.0
    kind = "disk"

    def __post_init__(self):
        what = "Disk"
        self.radius = _positive("radius", self.radius, what)
        self.rim_height = _positive("rim_height", self.rim_height, what, allow_zero=True)
        self.hole_radius = _positive("hole_radius", self.hole_radius, what, allow_zero=True)
        if self.hole_radius >= self.radius:
            raise DemInputError(f"Disk: hole_radius {self.hole_radius} must be < radius {self.radius}")
        self.center = _vec("center", self.center, what)
        self.normal = _unit("normal", self.normal, what)

    def elements(self):
        rows = [_row(kw.DISK, self.center, self.normal, self.hole_radius, self.radius)]
        if self.rim_height > 0:
            rows.append(_row(kw.CYLINDER, self.center, self.normal, self.radius, 0.0,
                             self.rim_height))
        return rows

    def reference_point(self):
        return self.center.copy()

    def extent(self):
        return math.hypot(self.radius, self.rim_height)


@dataclass
class Mesh(Geometry):
    """Triangle mesh, (n, 3, 3) vertices in metres; see :func:`read_stl`.  Both faces of each
    facet are solid; contacts across a shared edge are counted once."""

    triangles: np.ndarray = field(default_factory=lambda: np.zeros((0, 3, 3)))
    kind = "mesh"

    def __post_init__(self):
        t = np.asarray(self.triangles, dtype=float)
        if t.ndim != 3 or t.shape[1:] != (3, 3) or t.shape[0] == 0:
            raise DemInputError(f"Mesh: triangles must have shape (n, 3, 3) with n >= 1, got {t.shape}")
        n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
        area = np.linalg.norm(n, axis=1)
        if np.any(area <= 0):
            raise DemInputError(f"Mesh: triangle {int(np.argmin(area))} is degenerate (zero area)")
        self.triangles = t
        self.normals = n / area[:, None]

    @classmethod
    def from_stl(cls, path, scale: float = 1.0) -> "Mesh":
        """Read an ASCII or binary STL file; `scale` converts its units to metres (0.001 for mm)."""
        return cls(read_stl(path) * float(scale))

    def elements(self):
        return [_row(kw.TRIANGLE, t[0], t[1], t[2], n) for t, n in zip(self.triangles, self.normals)]

    def reference_point(self):
        return self.triangles.reshape(-1, 3).mean(axis=0)

    def extent(self):
        return float(np.linalg.norm(self.triangles.reshape(-1, 3) - self.reference_point(), axis=1).max())


def read_stl(path) -> np.ndarray:
    """Triangles (n, 3, 3) of an STL file, ASCII or binary, in the file's units."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise DemInputError(f"STL file {path}: cannot read ({exc.strerror})") from None
    if len(data) >= 84:
        (count,) = struct.unpack_from("<I", data, 80)
        if 84 + 50 * count == len(data):
            rec = np.frombuffer(data, dtype=np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)),
                                                      ("a", "<u2")]), count=count, offset=84)
            return rec["v"].astype(float)
    text = data.decode("ascii", errors="replace")
    if not text.lstrip().lower().startswith("solid"):
        raise DemInputError(f"STL file {path}: neither binary STL (size mismatch) nor ASCII STL")
    verts = []
    for lineno, line in enumerate(text.splitlines(), 1):
        parts = line.split()
        if parts and parts[0].lower() == "vertex":
            try:
                verts.append([float(x) for x in parts[1:4]])
            except ValueError:
                raise DemInputError(f"STL file {path}, line {lineno}: bad vertex {line.strip()!r}") from None
    if not verts or len(verts) % 3:
        raise DemInputError(f"STL file {path}: {len(verts)} vertices, not a whole number of triangles")
    return np.asarray(verts).reshape(-1, 3, 3)


def write_stl_ascii(path, triangles, name="mesh"):
    """Write triangles (n, 3, 3) as ASCII STL (for tests and users' devices)."""
    t = np.asarray(triangles, dtype=float)
    with open(path, "w") as f:
        f.write(f"solid {name}\n")
        for tri in t:
            n = np.cross(tri[1] - tri[0], tri[2] - tri[0])
            n = n / (np.linalg.norm(n) or 1.0)
            f.write(f"  facet normal {n[0]:.9e} {n[1]:.9e} {n[2]:.9e}\n    outer loop\n")
            for v in tri:
                f.write(f"      vertex {v[0]:.9e} {v[1]:.9e} {v[2]:.9e}\n")
            f.write("    endloop\n  endfacet\n")
        f.write(f"endsolid {name}\n")


class Wall:
    """A wall in a simulation: geometry, material, kinematics and the recorded load.

    ``force`` and ``torque`` are what the particles exert on the wall at the last step (N,
    N m; torque about the wall's reference point, which moves with it).
    """

    def __init__(self, sim, index: int, geometry: Geometry, material, name: str):
        self._sim = sim
        self.index = index
        self.geometry = geometry
        self.material = material
        self.name = name
        self.velocity_schedule: list[tuple[float, np.ndarray]] = []
        self.removal_time = math.inf
        self.angular_velocity = 0.0
        self.rotation_axis = np.array([0.0, 0.0, 1.0])
        self.rotation_point = geometry.reference_point()

    def __repr__(self):
        return f"Wall({self.name!r}, {self.geometry.kind})"

    def set_velocity(self, velocity, start: float = 0.0):
        """Translate at `velocity` (m/s, 3 numbers) from time `start` (s) on; call again with
        later start times for a piecewise-constant schedule."""
        v = _vec("velocity", velocity, f"wall {self.name!r}")
        start = float(start)
        if self.velocity_schedule and start <= self.velocity_schedule[-1][0]:
            raise DemInputError(f"wall {self.name!r}: velocity segments must start at increasing "
                                f"times; {start} <= {self.velocity_schedule[-1][0]}")
        self.velocity_schedule.append((start, v))
        self._sim._walls_changed()
        return self

    def remove_at(self, time: float):
        """The wall disappears at `time` (s): pulling a baffle."""
        self.removal_time = _positive("time", time, f"wall {self.name!r}", allow_zero=True)
        self._sim._walls_changed()
        return self

    def rotate(self, angular_velocity: float, axis=(0.0, 0.0, 1.0), point=None):
        """Rotate at `angular_velocity` (rad/s) about `axis` through `point` (m)."""
        what = f"wall {self.name!r}"
        self.angular_velocity = float(angular_velocity)
        self.rotation_axis = _unit("axis", axis, what)
        self.rotation_point = self.geometry.reference_point() if point is None else _vec("point", point, what)
        self._sim._walls_changed()
        return self

    @property
    def force(self) -> np.ndarray:
        return self._sim._wforce[self.index].copy()

    @property
    def torque(self) -> np.ndarray:
        return self._sim._wtorque[self.index].copy()

    @property
    def displacement(self) -> np.ndarray:
        """Translation since time zero (m)."""
        return self._sim._wstate[self.index, kw.WALL_DISP:kw.WALL_DISP + 3].copy()

    @property
    def active(self) -> bool:
        return bool(self._sim._wstate[self.index, kw.WALL_ACTIVE])
