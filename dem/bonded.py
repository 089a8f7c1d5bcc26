"""Bonded-particle seeds: a seed shape filled with equal spheres that parallel bonds join.

A seed is modelled (as Study A in docs/sources.md does) as an agglomerate of equal
spheres ("elements") of radius r filling the seed's contour, joined by parallel bonds
(:mod:`dem.kernels.bonds`).  This module builds the agglomerate:

1. **Shape.**  :class:`Ellipsoid` (the three axes L x W x T of the seed, x along the length,
   y along the width, z along the thickness) or :class:`MeshShape` (a closed, watertight
   triangle surface, e.g. a scanned seed read with :func:`dem.read_stl`; the point-in-mesh
   test casts a ray from each point and counts the facets it crosses, odd = inside).
2. **Packing** of the element centres inside the shape (a centre is kept when it lies
   inside the contour; with ``inside="whole"`` only when the whole element does):

   * ``"fcc"``: face-centred cubic, the close-packed layers normal to z (stacking ABC),
     nearest neighbours at 2r (touching), 12 neighbours, solid fraction 0.7405 in bulk;
   * ``"hcp"``: hexagonal close packed, the same layers stacked ABAB;
   * ``"random"``: a random close packing: centres drawn uniformly in the shape (count
     from the random-close-packing number density 0.64 / (4/3 pi r^3) times the shape
     volume, or given) and pushed apart until no two overlap by more than 0.5 % of r
     (iterative overlap removal, the centres kept inside the shape); reproducible from
     ``seed``.

   A lattice has to be placed: of a fixed set of offsets (a quarter of the lattice step
   in each direction) the one is taken whose filled model matches the shape's extents
   best (the bounding box of the elements against L, W, T), so that the model is as long,
   wide and thick as the seed within about one layer.  The model's own extents are
   reported (:attr:`BondedSeed.extents`): the platen of a compression test meets the
   model's top, not the contour's.
3. **Density compensation.**  Spheres leave voids, so the elements' density is raised to
   keep the real seed's mass: rho_e = rho_seed V_seed / (n 4/3 pi r^3), V_seed the shape's
   volume by default (or the measured seed volume, if given).  Study A raises 954 to
   1063 kg/m^3 (x 1.114) for 440 spheres of 0.35 mm.  The fcc fill of the 9.32 x 5.00 x
   4.57 mm ellipsoid has 459 centres inside it (hcp 465; elements wholly inside: 311; a
   random close packing: 397), 6.6 % of the spheres' volume outside the contour; keeping
   the ellipsoid's mass (111.5 mm^3) needs x 1.353 (1290 kg/m^3), keeping the mass of the
   measured mean volume (75.13 mm^3, SPEC) x 0.911.  Study A's factor lies between, as the
   volume of its scanned contour does.  (For a quasi-static crush test the density only
   sets the time step and the tiny weight.)
4. **Bonds** form between elements whose centres are closer than the formation distance
   (default: touching elements, 2 r (1 + 0.05)).
5. **Time step**: :func:`critical_time_step` estimates the stability limit of spheres
   joined by springs (bonds, and Hertz-Mindlin contacts linearised at their overlap by
   :func:`hertz_mindlin_springs`); dem.Simulation.bond_critical_time_step uses it.

The bond radius question (which of Study A's "bond radius" H is) is discussed in
:mod:`dem.labtests.compression`; this module takes both the formation distance and the
bonded-disk radius as separate numbers.

SI units (m, kg, kg/m^3).  Bad input raises :class:`dem.DemInputError`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from dem.errors import DemInputError

__all__ = ["Ellipsoid", "MeshShape", "BondedSeed", "pack_spheres", "build_bonded_seed",
           "critical_time_step", "hertz_mindlin_springs", "RANDOM_CLOSE_PACKING", "PACKINGS"]

PACKINGS = ("fcc", "hcp", "random")
RANDOM_CLOSE_PACKING = 0.64        # solid fraction of a random close packing of equal spheres
_TOUCH_TOLERANCE = 0.05            # default formation distance: 2 r (1 + this)
_RANDOM_MAX_OVERLAP = 0.005        # random packing: largest overlap left, fraction of r


def _number(name, value, what, lo=0.0, allow_equal=False, hi=None):
    try:
        x = float(value)
    except (TypeError, ValueError, OverflowError):
        raise DemInputError(f"{what}: {name} = {value!r} is not a number") from None
    ok = math.isfinite(x) and (x >= lo if allow_equal else x > lo) and (hi is None or x <= hi)
    if not ok:
        rng = f"{'>=' if allow_equal else '>'} {lo:g}" + (f" and <= {hi:g}" if hi is not None else "")
        raise DemInputError(f"{what}: {name} = {value!r} must be finite and {rng}")
    return x


# ---------------------------------------------------------------------------- shapes
@dataclass
class Ellipsoid:
    """Ellipsoid of full axes length x width x thickness (m) centred at the origin: x along
    the length, y the width, z the thickness."""

    length: float
    width: float
    thickness: float

    def __post_init__(self):
        for k in ("length", "width", "thickness"):
            setattr(self, k, _number(k, getattr(self, k), "Ellipsoid"))
        self.semi_axes = 0.5 * np.array([self.length, self.width, self.thickness])

    @property
    def volume(self) -> float:
        """m^3."""
        a, b, c = self.semi_axes
        return 4.0 / 3.0 * math.pi * a * b * c

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3): lowest and highest corner of the bounding box, m."""
        return np.vstack([-self.semi_axes, self.semi_axes])

    def contains(self, points) -> np.ndarray:
        p = np.asarray(points, float).reshape(-1, 3)
        return ((p / self.semi_axes) ** 2).sum(axis=1) < 1.0

    def depth(self, points) -> np.ndarray:
        """Distance from each point to the surface (m), positive inside.  The nearest
        surface point is x_i = a_i^2 p_i / (a_i^2 + t) with t the root of
        sum (a_i p_i / (a_i^2 + t))^2 = 1 on (-min a_i^2, inf), found by bisection."""
        ax = self.semi_axes
        p = np.maximum(np.abs(np.asarray(points, float).reshape(-1, 3)), 1e-12 * ax.min())
        inside = ((p / ax) ** 2).sum(axis=1) < 1.0
        lo = np.full(p.shape[0], -(ax.min() ** 2))
        hi = np.linalg.norm(p, axis=1) * ax.max() + ax.max() ** 2
        for _ in range(200):
            t = 0.5 * (lo + hi)
            f = ((ax * p / (ax ** 2 + t[:, None])) ** 2).sum(axis=1) - 1.0
            lo = np.where(f > 0, t, lo)
            hi = np.where(f > 0, hi, t)
        t = 0.5 * (lo + hi)
        x = ax ** 2 * p / (ax ** 2 + t[:, None])
        d = np.linalg.norm(p - x, axis=1)
        return np.where(inside, d, -d)

    def project_inside(self, points, margin=0.0) -> np.ndarray:
        """Points outside the ellipsoid shrunk by `margin` pulled back onto it radially."""
        p = np.asarray(points, float)
        ax = np.maximum(self.semi_axes - margin, 1e-12)
        s = np.sqrt(((p / ax) ** 2).sum(axis=1))
        k = np.where(s > 1.0, (1.0 - 1e-9) / np.maximum(s, 1e-300), 1.0)
        return p * k[:, None]

    def describe(self) -> str:
        return (f"ellipsoid {1e3 * self.length:.4g} x {1e3 * self.width:.4g} x "
                f"{1e3 * self.thickness:.4g} mm")


class MeshShape:
    """A closed triangle surface as a seed contour.

    triangles (n, 3, 3) in metres (e.g. ``dem.read_stl(path) * 0.001`` for a file in mm), or
    use :meth:`from_stl`.  The surface must be closed (every edge shared by exactly two
    facets): its volume comes from the divergence theorem and the inside test casts rays.
    """

    def __init__(self, triangles):
        t = np.asarray(triangles, float)
        if t.ndim != 3 or t.shape[1:] != (3, 3) or t.shape[0] < 4 or not np.all(np.isfinite(t)):
            raise DemInputError(f"MeshShape: triangles must be finite with shape (n, 3, 3), n >= 4;"
                                f" got {t.shape}")
        area = np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)
        scale = np.ptp(t.reshape(-1, 3), axis=0).max()
        if np.any(area <= 1e-14 * scale ** 2):
            raise DemInputError(f"MeshShape: facet {int(np.argmin(area))} is degenerate (zero area)")
        # closed surface: every edge (vertices merged at 1e-9 of the size) in exactly two facets
        v = t.reshape(-1, 3)
        key = np.round(v / (1e-9 * scale)).astype(np.int64)
        _, vid = np.unique(key, axis=0, return_inverse=True)
        vid = vid.reshape(-1, 3)
        edges = np.sort(np.concatenate([vid[:, [0, 1]], vid[:, [1, 2]], vid[:, [2, 0]]]), axis=1)
        _, counts = np.unique(edges, axis=0, return_counts=True)
        if np.any(counts != 2):
            raise DemInputError(f"MeshShape: the surface is not closed: {int((counts != 2).sum())} "
                                f"edge(s) are not shared by exactly two facets; a seed contour "
                                f"must be a closed (watertight) surface")
        vol = float(np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum() / 6.0)
        if abs(vol) <= 0.0:
            raise DemInputError("MeshShape: the surface encloses no volume")
        self.triangles = t
        self._volume = abs(vol)
        self._bounds = np.vstack([v.min(axis=0), v.max(axis=0)])
        self._size = scale

    @classmethod
    def from_stl(cls, path, scale: float = 1.0) -> "MeshShape":
        """Read an ASCII or binary STL; `scale` turns its unit into metres (0.001 for mm)."""
        from dem.walls import read_stl
        return cls(read_stl(path) * _number("scale", scale, "MeshShape.from_stl"))

    @property
    def volume(self) -> float:
        """m^3 (divergence theorem)."""
        return self._volume

    @property
    def bounds(self) -> np.ndarray:
        return self._bounds.copy()

    # the ray direction of the inside test: fixed and irrational, so that a ray meets no
    # edge or vertex of a regular mesh exactly
    _RAY = np.array([0.5773502691896258, 0.5345224838248488, 0.6172133998483676])

    def _ray_grid(self):
        """Facets binned by their bounding box in the plane normal to the ray (a uniform
        grid of about one facet per cell): a ray can only cross the facets of its cell."""
        if getattr(self, "_grid", None) is None:
            d = self._RAY / np.linalg.norm(self._RAY)
            e1 = np.cross(d, [1.0, 0.0, 0.0])
            e1 /= np.linalg.norm(e1)
            e2 = np.cross(d, e1)
            basis = np.vstack([e1, e2])
            uv = self.triangles @ basis.T                       # (m, 3, 2)
            lo, hi = uv.min(axis=1), uv.max(axis=1)
            glo = lo.min(axis=0) - 1e-9 * self._size
            size = max(float(np.median((hi - lo).max(axis=1))) * 2.0, 1e-12 * self._size)
            ng = np.maximum(1, np.ceil((hi.max(axis=0) - glo) / size).astype(int) + 1)
            c0 = np.floor((lo - glo) / size).astype(int)
            c1 = np.floor((hi - glo) / size).astype(int)
            cells, tris = [], []
            for t in range(uv.shape[0]):
                for i in range(c0[t, 0], c1[t, 0] + 1):
                    for j in range(c0[t, 1], c1[t, 1] + 1):
                        cells.append(i * ng[1] + j)
                        tris.append(t)
            cells = np.asarray(cells, np.int64)
            tris = np.asarray(tris, np.int64)
            order = np.argsort(cells, kind="stable")
            cells, tris = cells[order], tris[order]
            start = np.searchsorted(cells, np.arange(ng[0] * ng[1] + 1))
            self._grid = (d, basis, glo, size, ng, start, tris)
        return self._grid

    def contains(self, points) -> np.ndarray:
        """Inside test by ray casting (Moller-Trumbore): a ray from each point in a fixed,
        irrational direction; an odd number of facets crossed is inside.  Only the facets
        whose projection's bounding box covers the point are tested (a grid in the plane
        normal to the ray)."""
        p = np.asarray(points, float).reshape(-1, 3)
        d, basis, glo, size, ng, start, tris = self._ray_grid()
        uv = p @ basis.T
        ij = np.floor((uv - glo) / size).astype(int)
        inside_grid = (ij >= 0).all(axis=1) & (ij < ng).all(axis=1)
        cell = np.where(inside_grid, ij[:, 0] * ng[1] + ij[:, 1], -1)
        out = np.zeros(p.shape[0], bool)
        order = np.argsort(cell, kind="stable")
        cs = cell[order]
        bounds = np.flatnonzero(np.diff(cs)) + 1
        for grp in np.split(order, bounds):
            c = cell[grp[0]]
            if c < 0:
                continue
            t = self.triangles[tris[start[c]:start[c + 1]]]
            if t.shape[0] == 0:
                continue
            v0 = t[:, 0]
            e1 = t[:, 1] - v0
            e2 = t[:, 2] - v0
            h = np.cross(d, e2)
            a = np.einsum("ij,ij->i", e1, h)
            ok = np.abs(a) > 1e-300
            f = np.where(ok, 1.0 / np.where(ok, a, 1.0), 0.0)
            sv = p[grp][:, None, :] - v0[None, :, :]
            u = f * np.einsum("kmj,mj->km", sv, h)
            qv = np.cross(sv, e1[None, :, :])
            w = f * (qv @ d)
            tt = f * np.einsum("mj,kmj->km", e2, qv)
            hit = ok & (u >= 0) & (w >= 0) & (u + w <= 1) & (tt > 0)
            out[grp] = (hit.sum(axis=1) % 2) == 1
        return out

    def depth(self, points) -> np.ndarray:
        """Distance to the surface (m), positive inside (nearest point on each facet)."""
        p = np.asarray(points, float).reshape(-1, 3)
        best = np.full(p.shape[0], np.inf)
        t = self.triangles
        chunk = max(1, int(1e6 // max(1, t.shape[0])))
        for s in range(0, p.shape[0], chunk):
            q = p[s:s + chunk]
            best[s:s + chunk] = _point_triangle_distance(q, t).min(axis=1)
        return np.where(self.contains(p), best, -best)

    def project_inside(self, points, margin=0.0) -> np.ndarray:
        """Points that left the shape are moved back toward the centroid until inside."""
        p = np.asarray(points, float).copy()
        c = self.triangles.reshape(-1, 3).mean(axis=0)
        out = ~self.contains(p)
        k = 1.0
        while out.any() and k > 1e-3:
            k *= 0.9
            p[out] = c + (p[out] - c) * 0.9
            out[out] = ~self.contains(p[out])
        return p

    def describe(self) -> str:
        ext = 1e3 * np.ptp(self._bounds, axis=0)
        return f"mesh of {self.triangles.shape[0]} facets, {ext[0]:.4g} x {ext[1]:.4g} x {ext[2]:.4g} mm"


def _point_triangle_distance(p, tri):
    """Distances (k, m) from points p (k, 3) to triangles tri (m, 3, 3) (Ericson's regions)."""
    a = tri[None, :, 0]
    b = tri[None, :, 1]
    c = tri[None, :, 2]
    P = p[:, None, :]
    ab, ac, ap = b - a, c - a, P - a

    def dot(x, y):
        return (x * y).sum(-1)

    d1, d2 = dot(ab, ap), dot(ac, ap)
    bp = P - b
    d3, d4 = dot(ab, bp), dot(ac, bp)
    cp = P - c
    d5, d6 = dot(ab, cp), dot(ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    denom = va + vb + vc
    denom = np.where(np.abs(denom) > 0, denom, 1e-300)
    v = vb / denom
    w = vc / denom
    q = a + ab * v[..., None] + ac * w[..., None]            # interior by default
    # vertex and edge regions, checked in reverse priority so the first match wins last
    with np.errstate(divide="ignore", invalid="ignore"):
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        t_ac = d2 / (d2 - d6)
        t_ab = d1 / (d1 - d3)
    region = [
        ((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), b + (c - b) * np.nan_to_num(t_bc)[..., None]),
        ((vb <= 0) & (d2 >= 0) & (d6 <= 0), a + ac * np.nan_to_num(t_ac)[..., None]),
        ((d6 >= 0) & (d5 <= d6), np.broadcast_to(c, q.shape)),
        ((vc <= 0) & (d1 >= 0) & (d3 <= 0), a + ab * np.nan_to_num(t_ab)[..., None]),
        ((d3 >= 0) & (d4 <= d3), np.broadcast_to(b, q.shape)),
        ((d1 <= 0) & (d2 <= 0), np.broadcast_to(a, q.shape)),
    ]
    for mask, val in region:
        q = np.where(mask[..., None], val, q)
    return np.linalg.norm(P - q, axis=-1)


def _as_shape(shape):
    if isinstance(shape, (Ellipsoid, MeshShape)):
        return shape
    raise DemInputError(f"shape must be a dem.bonded.Ellipsoid or MeshShape, got {type(shape).__name__}")


# ---------------------------------------------------------------------------- packings
def _layer_lattice(bounds, radius, stacking, offset):
    """Close-packed hexagonal layers normal to z (nearest neighbours 2 r), covering bounds
    (2, 3) with a margin; stacking "fcc" (ABC) or "hcp" (AB); offset (3,) in units of the
    lattice steps (x: 2r, y: sqrt(3) r, z: layer spacing)."""
    d = 2.0 * radius
    dy = math.sqrt(3.0) * radius               # row spacing within a layer
    dz = d * math.sqrt(2.0 / 3.0)              # layer spacing
    lo = bounds[0] - 2 * d
    hi = bounds[1] + 2 * d
    centre = 0.5 * (bounds[0] + bounds[1])
    k0 = np.floor((lo - centre) / np.array([d, dy, dz])).astype(int) - 1
    k1 = np.ceil((hi - centre) / np.array([d, dy, dz])).astype(int) + 1
    ix = np.arange(k0[0], k1[0] + 1)
    iy = np.arange(k0[1], k1[1] + 1)
    iz = np.arange(k0[2], k1[2] + 1)
    X, Y, Z = np.meshgrid(ix, iy, iz, indexing="ij")
    X, Y, Z = X.ravel(), Y.ravel(), Z.ravel()
    layer = np.mod(Z, 3 if stacking == "fcc" else 2)
    # in-layer triangular lattice: odd rows shifted by r; layer B (C) shifted by the
    # centroid of a triangle (r, r/sqrt(3)) (twice that)
    x = X * d + np.mod(Y, 2) * radius + layer * radius
    y = Y * dy + layer * radius / math.sqrt(3.0)
    z = Z * dz
    P = np.column_stack([x, y, z]) + centre + np.asarray(offset) * np.array([d, dy, dz])
    return P


def _lattice_fill(shape, radius, stacking, whole):
    """The lattice fill of `shape` whose element bounding box matches the shape's best."""
    b = shape.bounds
    target = np.ptp(b, axis=0)
    best = None
    for fz in (0.0, 0.25, 0.5, 0.75):
        for fx in (0.0, 0.25, 0.5, 0.75):
            for fy in (0.0, 0.5):
                P = _layer_lattice(b, radius, stacking, (fx, fy, fz))
                keep = (P[:, 0] > b[0, 0]) & (P[:, 0] < b[1, 0]) & (P[:, 1] > b[0, 1]) & \
                       (P[:, 1] < b[1, 1]) & (P[:, 2] > b[0, 2]) & (P[:, 2] < b[1, 2])
                P = P[keep]
                P = P[shape.depth(P) >= radius] if whole else P[shape.contains(P)]
                if P.shape[0] < 2:
                    continue
                ext = np.ptp(P, axis=0) + 2.0 * radius
                err = float((((ext - target) / target) ** 2).sum())
                key = (round(err, 9), -P.shape[0])
                if best is None or key < best[0]:
                    best = (key, P)
    if best is None:
        return np.zeros((0, 3))
    return best[1]


def _random_fill(shape, radius, n, seed, whole, max_iter=4000):
    """n centres inside the shape, pushed apart until overlaps are below 0.5 % of r."""
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(seed)
    b = shape.bounds
    margin = radius if whole else 0.0

    def ok(P):
        return shape.depth(P) >= radius if whole else shape.contains(P)

    pts = np.zeros((0, 3))
    while pts.shape[0] < n:
        cand = b[0] + (b[1] - b[0]) * rng.random((max(4 * n, 1000), 3))
        cand = cand[ok(cand)]
        pts = np.vstack([pts, cand])
        if pts.shape[0] == 0 and cand.shape[0] == 0:
            break
    P = pts[:n].copy()
    d = 2.0 * radius
    tol = _RANDOM_MAX_OVERLAP * radius
    for it in range(max_iter):
        pairs = cKDTree(P).query_pairs(d - tol, output_type="ndarray")
        if pairs.size == 0:
            return P, it
        i, j = pairs[:, 0], pairs[:, 1]
        v = P[j] - P[i]
        dist = np.linalg.norm(v, axis=1)
        dist = np.where(dist > 1e-12 * d, dist, 1e-12 * d)
        u = v / dist[:, None]
        over = d - dist
        # each partner moves half the overlap (a little more, to reach it in fewer sweeps)
        shift = 0.55 * over[:, None] * u
        disp = np.zeros_like(P)
        np.add.at(disp, i, -shift)
        np.add.at(disp, j, shift)
        # a little noise breaks symmetric deadlocks
        disp += 1e-3 * tol * rng.standard_normal(P.shape)
        P = P + disp
        P = shape.project_inside(P, margin)
        if whole:
            bad = shape.depth(P) < radius
            if bad.any():
                P[bad] = shape.project_inside(P[bad], margin * 1.01)
    return P, max_iter


def pack_spheres(shape, radius: float, packing: str = "fcc", n: int | None = None,
                 seed: int = 0, inside: str = "centre") -> np.ndarray:
    """Centres (n, 3), m, of equal spheres of `radius` (m) packed in `shape`.

    packing: "fcc", "hcp" (regular, touching, layers normal to z) or "random" (random
    close packing, n elements: default 0.64 V / (4/3 pi r^3), reproducible from `seed`).
    inside: "centre" (a centre inside the contour is kept: the model's envelope reaches
    about r beyond it between the lattice gaps) or "whole" (elements entirely inside).
    """
    shape = _as_shape(shape)
    r = _number("radius", radius, "pack_spheres")
    if packing not in PACKINGS:
        raise DemInputError(f"pack_spheres: packing = {packing!r} must be one of {', '.join(PACKINGS)}")
    if inside not in ("centre", "whole"):
        raise DemInputError(f"pack_spheres: inside = {inside!r} must be 'centre' or 'whole'")
    whole = inside == "whole"
    ext = np.ptp(shape.bounds, axis=0)
    if 2.0 * r > ext.min() * (1.0 if not whole else 0.999999):
        raise DemInputError(
            f"pack_spheres: element radius {r:.4g} m cannot fill the shape ({shape.describe()}): "
            f"the element diameter {2e3 * r:.4g} mm must be below the smallest extent "
            f"{1e3 * ext.min():.4g} mm")
    if packing in ("fcc", "hcp"):
        if n is not None:
            raise DemInputError("pack_spheres: n is set by the lattice for 'fcc' and 'hcp'; "
                                "give n only for packing='random'")
        P = _lattice_fill(shape, r, packing, whole)
    else:
        n_rcp = int(round(RANDOM_CLOSE_PACKING * shape.volume / (4.0 / 3.0 * math.pi * r ** 3)))
        if n is None:
            n = n_rcp
        if not (isinstance(n, (int, np.integer)) and n >= 2):
            raise DemInputError(f"pack_spheres: n = {n!r} must be a whole number >= 2")
        if n > 1.15 * n_rcp:
            raise DemInputError(
                f"pack_spheres: n = {n} elements of radius {r:.4g} m do not fit in the shape "
                f"({shape.describe()}) as a random packing: at most about {int(1.15 * n_rcp)} "
                f"(random close packing 0.64 of {shape.volume * 1e9:.4g} mm^3)")
        P, it = _random_fill(shape, r, int(n), seed, whole)
        from scipy.spatial import cKDTree
        pairs = cKDTree(P).query_pairs(2 * r * (1 - 2 * _RANDOM_MAX_OVERLAP), output_type="ndarray")
        if pairs.size:
            raise DemInputError(
                f"pack_spheres: could not place {n} elements of radius {r:.4g} m in the shape "
                f"without overlap ({pairs.shape[0]} pairs still overlap); ask for fewer (n) "
                f"or smaller elements")
    if P.shape[0] < 2:
        raise DemInputError(
            f"pack_spheres: element radius {r:.4g} m cannot fill the shape ({shape.describe()}): "
            f"{P.shape[0]} element(s) fit; use a smaller radius")
    return P


# ---------------------------------------------------------------------------- the seed
@dataclass
class BondedSeed:
    """A packed seed: element centres (n, 3) m in the shape's frame, radius m, element
    density kg/m^3 (compensated), the bonded pairs (nb, 2) by index, and what it came from."""

    centres: np.ndarray
    radius: float
    element_density: float
    pairs: np.ndarray
    formation_distance: float
    shape_volume: float
    seed_volume: float
    seed_density: float
    packing: str
    shape_description: str
    info: dict = field(default_factory=dict)

    @property
    def n_elements(self) -> int:
        return int(self.centres.shape[0])

    @property
    def n_bonds(self) -> int:
        return int(self.pairs.shape[0])

    @property
    def element_volume(self) -> float:
        """Sum of the element volumes, m^3."""
        return self.n_elements * 4.0 / 3.0 * math.pi * self.radius ** 3

    @property
    def mass(self) -> float:
        """Mass of the model, kg (equals the real seed's with density compensation)."""
        return self.element_density * self.element_volume

    @property
    def compensation_factor(self) -> float:
        return self.element_density / self.seed_density

    @property
    def bonds_per_element(self) -> float:
        return 2.0 * self.n_bonds / self.n_elements

    @property
    def extents(self) -> np.ndarray:
        """Extents of the model (element surfaces) along x, y, z, m."""
        return np.ptp(self.centres, axis=0) + 2.0 * self.radius

    def summary(self) -> str:
        e = 1e3 * self.extents
        return (f"{self.n_elements} elements of radius {1e3 * self.radius:.4g} mm ({self.packing}) in "
                f"the {self.shape_description}; model {e[0]:.3g} x {e[1]:.3g} x {e[2]:.3g} mm; "
                f"{self.n_bonds} bonds ({self.bonds_per_element:.2f} per element, formation "
                f"distance {1e3 * self.formation_distance:.4g} mm); element density "
                f"{self.element_density:.1f} kg/m^3 (x {self.compensation_factor:.3f} of "
                f"{self.seed_density:g}); mass {1e6 * self.mass:.4g} mg")

    def add_to(self, sim, material, offset=(0.0, 0.0, 0.0), **bond):
        """Add the elements to `sim` as spheres of `material` (the material's density should
        be :attr:`element_density`) shifted by offset (m), and bond the pairs with the bond
        parameters `bond` (normal_stiffness, shear_stiffness, normal_strength,
        shear_strength, radius; see Simulation.add_bond).  Returns the sphere indices."""
        idx = sim.add_spheres(material, positions=self.centres + np.asarray(offset, float),
                              radii=self.radius)
        if self.n_bonds:
            sim.add_bond(idx[self.pairs[:, 0]], idx[self.pairs[:, 1]], **bond)
        return idx


def build_bonded_seed(shape, radius: float, packing: str = "fcc", *, seed_density: float = 954.0,
                      seed_volume: float | None = None, formation_distance: float | None = None,
                      n: int | None = None, seed: int = 0, inside: str = "centre") -> BondedSeed:
    """Fill `shape` with elements of `radius` (m) and find the bonded pairs.

    packing, n, seed, inside: see :func:`pack_spheres`.  seed_density (kg/m^3): the real
    seed's density; the elements get rho_seed V_seed / (n 4/3 pi r^3), V_seed = seed_volume
    (m^3) or by default the shape's volume, so that the model keeps the seed's mass.
    formation_distance (m): bonds join elements whose centres are closer than this
    (default 2 r (1 + 0.05): touching elements).  It must be > 2 r (1 - 0.01)
    for a lattice (else no bond forms) and at most the shape's largest extent.
    """
    shape = _as_shape(shape)
    r = _number("radius", radius, "build_bonded_seed")
    rho = _number("seed_density", seed_density, "build_bonded_seed")
    P = pack_spheres(shape, r, packing, n=n, seed=seed, inside=inside)
    vs = shape.volume if seed_volume is None else _number("seed_volume", seed_volume, "build_bonded_seed")
    fd = 2.0 * r * (1.0 + _TOUCH_TOLERANCE) if formation_distance is None else _number(
        "formation_distance", formation_distance, "build_bonded_seed")
    if fd < 2.0 * r * 0.99 and packing != "random":
        raise DemInputError(
            f"build_bonded_seed: formation_distance = {fd:.4g} m forms no bond in a "
            f"{packing} packing whose neighbours are 2 r = {2 * r:.4g} m apart; it must be "
            f">= {2 * r * 0.99:.4g} m")
    if fd > np.ptp(shape.bounds, axis=0).max():
        raise DemInputError(f"build_bonded_seed: formation_distance = {fd:.4g} m is larger than "
                            f"the shape ({shape.describe()})")
    from scipy.spatial import cKDTree
    pairs = cKDTree(P).query_pairs(fd, output_type="ndarray")
    pairs = np.sort(pairs, axis=1) if pairs.size else np.zeros((0, 2), np.int64)
    pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))] if pairs.size else pairs
    n_el = P.shape[0]
    rho_e = rho * vs / (n_el * 4.0 / 3.0 * math.pi * r ** 3)
    # unbonded elements (no bond within the formation distance) would fall out of the seed
    deg = np.bincount(pairs.ravel(), minlength=n_el) if pairs.size else np.zeros(n_el, int)
    info = {"unbonded_elements": int((deg == 0).sum()),
            "outside_fraction": float(_outside_fraction(shape, P, r))}
    return BondedSeed(centres=P, radius=r, element_density=rho_e, pairs=pairs.astype(np.int64),
                      formation_distance=fd, shape_volume=shape.volume, seed_volume=vs,
                      seed_density=rho, packing=packing, shape_description=shape.describe(),
                      info=info)


def _outside_fraction(shape, centres, radius, n_probe=64, seed=12345):
    """Fraction of the elements' volume outside the contour (Monte Carlo, fixed probes)."""
    rng = np.random.default_rng(seed)
    u = rng.standard_normal((n_probe, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    s = rng.random(n_probe) ** (1.0 / 3.0)
    probes = (u * s[:, None]) * radius                        # uniform in a ball
    pts = (centres[:, None, :] + probes[None]).reshape(-1, 3)
    return 1.0 - shape.contains(pts).mean()


# ---------------------------------------------------------------------------- time step
def critical_time_step(mass, inertia, pos, rad, I, J, kn, kt, kw, kb, damping=0.0) -> float:
    """Estimated critical (stability) step, s, of explicit integration for spheres joined by
    linear springs; inf without springs.

    mass (N,) kg, inertia (N,) kg m^2, pos (N, 3) m, rad (N,) m: the spheres.  Spring s
    joins sphere I[s] to sphere J[s] (J[s] < 0: to an immovable wall; the spring's point is
    then at the sphere's surface, arm r), with a normal spring kn, a shear spring kt at the
    spring's point (N/m), a twisting spring kw and a bending spring kb (N m/rad); between
    two spheres the point splits the line of centres in the ratio of the radii.

    Leapfrog is stable for dt < 2 / omega_max.  omega_max^2 is estimated as 2 lambda_max
    over the spheres of each sphere's own 6 x 6 mass-normalised stiffness block (its
    translation and rotation; the shear spring acts at the arm, so it also turns the
    sphere): the mode in which the neighbours move opposite to it.  The factor 2 is exact
    for a pair of equal spheres, a chain and the face-centred cubic lattice of equal
    spheres joined by normal springs (omega_max^2 = 8 k / m at the zone boundary); a heavy
    neighbour or a wall makes it conservative by up to a factor 2 in omega^2.  Measured
    on bonded fills of Study A's seed: stable at 1.1 times the estimate, unstable at 1.3.
    damping: the largest viscous damping ratio zeta of the springs' dashpots; a damped
    oscillator's leapfrog limit is 2 (sqrt(1 + zeta^2) - zeta) / omega.
    """
    I = np.asarray(I, np.int64).reshape(-1)
    J = np.asarray(J, np.int64).reshape(-1)
    ns = I.size
    if ns == 0:
        return math.inf
    pos = np.asarray(pos, float)
    rad = np.asarray(rad, float)
    kn, kt, kw, kb = (np.broadcast_to(np.asarray(k, float), (ns,)) for k in (kn, kt, kw, kb))
    wall = J < 0
    Jc = np.where(wall, I, J)
    dvec = pos[Jc] - pos[I]
    d = np.linalg.norm(dvec, axis=1)
    ri, rj = rad[I], rad[Jc]
    with np.errstate(invalid="ignore", divide="ignore"):
        nvec = np.where(wall[:, None], np.array([0.0, 0.0, 1.0]), dvec / np.where(d > 0, d, 1.0)[:, None])
    ai = np.where(wall, ri, d * ri / (ri + rj))
    aj = np.where(wall, 0.0, d - ai)
    nn = nvec[:, :, None] * nvec[:, None, :]
    P = np.eye(3)[None] - nn
    X = np.zeros((ns, 3, 3))                   # X theta = n x theta
    X[:, 0, 1], X[:, 0, 2] = -nvec[:, 2], nvec[:, 1]
    X[:, 1, 0], X[:, 1, 2] = nvec[:, 2], -nvec[:, 0]
    X[:, 2, 0], X[:, 2, 1] = -nvec[:, 1], nvec[:, 0]
    Kf = kn[:, None, None] * nn + kt[:, None, None] * P
    Km = kw[:, None, None] * nn + kb[:, None, None] * P
    KX = Kf @ X
    XKX = np.swapaxes(X, 1, 2) @ KX
    n = pos.shape[0]
    K = np.zeros((n, 36))
    for idx, arm, keep in ((I, ai, np.ones(ns, bool)), (Jc, -aj, ~wall)):
        # the spring point's displacement for this sphere: u + theta x (arm n) = u - arm X theta,
        # so its block is B^T Kf B with B = [1, -arm X], plus the moment springs on theta
        Kb = np.empty((ns, 6, 6))
        Kb[:, :3, :3] = Kf
        Kb[:, :3, 3:] = -arm[:, None, None] * KX
        Kb[:, 3:, :3] = np.swapaxes(Kb[:, :3, 3:], 1, 2)
        Kb[:, 3:, 3:] = arm[:, None, None] ** 2 * XKX + Km
        Kb = Kb.reshape(ns, 36)[keep]
        ix = idx[keep]
        for q in range(36):
            K[:, q] += np.bincount(ix, weights=Kb[:, q], minlength=n)
    K = K.reshape(n, 6, 6)
    used = np.unique(np.concatenate([I, J[~wall]]))
    m = np.asarray(mass, float)[used]
    inr = np.asarray(inertia, float)[used]
    s = np.concatenate([np.repeat((1.0 / np.sqrt(m))[:, None], 3, axis=1),
                        np.repeat((1.0 / np.sqrt(inr))[:, None], 3, axis=1)], axis=1)
    Kn = K[used] * s[:, :, None] * s[:, None, :]
    lam = float(np.linalg.eigvalsh(Kn)[:, -1].max())
    z = float(damping)
    return 2.0 * (math.sqrt(1.0 + z * z) - z) / math.sqrt(2.0 * lam) if lam > 0 else math.inf


def hertz_mindlin_springs(pos, rad, mat, table_e, table_g, wall_pairs=(), margin=0.0):
    """Tangent stiffnesses (N/m) of the Hertz-Mindlin contacts present now, for
    :func:`critical_time_step`: normal S_n = 2 E* sqrt(R* delta), tangential
    S_t = 8 G* sqrt(R* delta) (SPEC).  pos (N, 3), rad (N,): spheres; mat (N,) their
    material; table_e, table_g (M, M): E* and G* of each pair of materials.  wall_pairs:
    (sphere, overlap m, E*, G*) of wall contacts.  margin (m) is added to every overlap
    (and pairs that close within it are counted): the contacts a little later.  Returns
    I, J, kn, kt, rstar, delta (J = -1 for walls; rstar the contacts' effective radii and
    delta their overlaps with the margin, m)."""
    from scipy.spatial import cKDTree

    pos = np.asarray(pos, float)
    rad = np.asarray(rad, float)
    mg = float(margin)
    pairs = cKDTree(pos).query_pairs(2.0 * rad.max() + mg, output_type="ndarray")
    I = np.zeros(0, np.int64)
    J = np.zeros(0, np.int64)
    kn = np.zeros(0)
    kt = np.zeros(0)
    rs = np.zeros(0)
    dl = np.zeros(0)
    if pairs.size:
        i, j = pairs[:, 0], pairs[:, 1]
        d = np.linalg.norm(pos[j] - pos[i], axis=1)
        delta = rad[i] + rad[j] - d + mg
        ok = delta > 0
        i, j, delta = i[ok], j[ok], delta[ok]
        rstar = rad[i] * rad[j] / (rad[i] + rad[j])
        root = np.sqrt(rstar * delta)
        I, J = i.astype(np.int64), j.astype(np.int64)
        kn = 2.0 * table_e[mat[i], mat[j]] * root
        kt = 8.0 * table_g[mat[i], mat[j]] * root
        rs = rstar
        dl = delta
    if len(wall_pairs):
        w = np.asarray(wall_pairs, float).reshape(-1, 4)
        iw = w[:, 0].astype(np.int64)
        root = np.sqrt(rad[iw] * np.maximum(w[:, 1] + mg, 0.0))
        I = np.concatenate([I, iw])
        J = np.concatenate([J, np.full(iw.size, -1, np.int64)])
        kn = np.concatenate([kn, 2.0 * w[:, 2] * root])
        kt = np.concatenate([kt, 8.0 * w[:, 3] * root])
        rs = np.concatenate([rs, rad[iw]])
        dl = np.concatenate([dl, np.maximum(w[:, 1] + mg, 0.0)])
    return I, J, kn, kt, rs, dl
