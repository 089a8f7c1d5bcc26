"""Multi-sphere seed templates: an (L, W, T) seed filled with overlapping spheres.

A template is a rigid set of spheres in its body frame: origin at the centre of mass of the
union, x along the length, y along the width, z along the thickness (for an ellipsoid
fill).  ``scale`` multiplies every length, so one template serves a whole size
distribution.

Mass properties of the union
----------------------------
The sum of the member spheres' masses counts every overlap twice, so the mass, centre of
mass and inertia tensor are integrals over the union.  They are computed here ray by ray:
each member sphere is cut into rays from its centre (Gauss-Legendre in cos(theta), uniform
in phi); along each ray the intervals inside other members are found in closed form, and
the radial moments of the ray (int r^2, r^3, r^4 dr) are integrated exactly, each piece
weighted by 1 / (number of members covering it).  So the only numerical quadrature is over
directions, where the integrand is continuous; the error is far below 0.1 % for the
templates built here (tests compare with a fine voxel grid).  No library integrates over a
union of spheres, hence the hand-written code.
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from dem.errors import DemInputError
from dem.shapes import seed_volume

__all__ = ["SeedTemplate", "union_mass_properties"]


def _directions(n_theta: int, n_phi: int):
    """Unit vectors and solid-angle weights (sum 4 pi) of a product quadrature."""
    x, w = np.polynomial.legendre.leggauss(n_theta)     # cos(theta) nodes on [-1, 1]
    phi = (np.arange(n_phi) + 0.5) * (2.0 * math.pi / n_phi)
    ct = np.repeat(x, n_phi)
    st = np.sqrt(1.0 - ct ** 2)
    ph = np.tile(phi, n_theta)
    u = np.column_stack([st * np.cos(ph), st * np.sin(ph), ct])
    wt = np.repeat(w, n_phi) * (2.0 * math.pi / n_phi)
    return u, wt


def union_mass_properties(centers, radii, density: float = 1.0, n_theta: int = 48,
                          n_phi: int = 96):
    """(volume m^3, mass kg, centre of mass (3,) m, inertia tensor about it (3, 3) kg m^2)
    of the union of spheres (centers (n, 3) m, radii (n,) m) of uniform density kg/m^3."""
    c = np.asarray(centers, float).reshape(-1, 3)
    r = np.asarray(radii, float).reshape(-1)
    u, wt = _directions(n_theta, n_phi)
    nray = u.shape[0]
    V = 0.0
    S1 = np.zeros(3)          # int x dV
    S2 = np.zeros((3, 3))     # int x x^T dV
    for k in range(c.shape[0]):
        ck, rk = c[k], r[k]
        d = np.linalg.norm(c - ck, axis=1)
        others = np.flatnonzero((d < rk + r) & (np.arange(c.shape[0]) != k))
        if others.size == 0:
            # a sphere that touches no other member: exact closed form
            v = 4.0 / 3.0 * math.pi * rk ** 3
            V += v
            S1 += v * ck
            S2 += v * np.outer(ck, ck) + np.eye(3) * (4.0 / 15.0 * math.pi * rk ** 5)
            continue
        # ray-sphere intervals [t_in, t_out] clipped to [0, rk], for every other member
        oc = ck - c[others]                                   # (m, 3)
        b = u @ oc.T                                          # (nray, m)
        cc = (oc ** 2).sum(axis=1) - r[others] ** 2           # (m,)
        disc = b ** 2 - cc
        hit = disc > 0.0
        sq = np.sqrt(np.where(hit, disc, 0.0))
        t0 = np.clip(np.where(hit, -b - sq, 0.0), 0.0, rk)
        t1 = np.clip(np.where(hit, -b + sq, 0.0), 0.0, rk)
        # breakpoints along each ray, sorted; coverage count in each piece
        pts = np.concatenate([np.zeros((nray, 1)), t0, t1, np.full((nray, 1), rk)], axis=1)
        pts.sort(axis=1)
        a, e = pts[:, :-1], pts[:, 1:]
        mid = 0.5 * (a + e)                                   # (nray, p)
        cover = 1 + ((mid[:, :, None] > t0[:, None, :]) & (mid[:, :, None] < t1[:, None, :])).sum(axis=2)
        inv = 1.0 / cover
        m2 = ((e ** 3 - a ** 3) / 3.0 * inv).sum(axis=1)       # int t^2 dt
        m3 = ((e ** 4 - a ** 4) / 4.0 * inv).sum(axis=1)
        m4 = ((e ** 5 - a ** 5) / 5.0 * inv).sum(axis=1)
        V += (wt * m2).sum()
        S1 += (wt * m2).sum() * ck + (wt * m3) @ u
        uu = (wt * m4)[:, None, None] * (u[:, :, None] * u[:, None, :])
        cu = (wt * m3) @ u
        S2 += ((wt * m2).sum() * np.outer(ck, ck) + np.outer(ck, cu) + np.outer(cu, ck)
               + uu.sum(axis=0))
    com = S1 / V
    second = density * (S2 - V * np.outer(com, com))          # int (x - com)(x - com)^T dm
    inertia = np.trace(second) * np.eye(3) - second
    return V, density * V, com, inertia


class SeedTemplate:
    """A rigid set of spheres standing for one seed (or any grain).

    SeedTemplate(centers, radii, seed_volume=None): explicit spheres (any frame, m); they
    are shifted so that the origin is the union's centre of mass.  ``seed_volume`` (m^3) is
    the volume of the real grain the template stands for (used by density compensation);
    default: the union's volume.
    """

    def __init__(self, centers, radii, seed_volume: float | None = None, *, name: str = "custom"):
        c = np.asarray(centers, float)
        r = np.asarray(radii, float).reshape(-1)
        if c.ndim != 2 or c.shape[1] != 3 or c.shape[0] != r.shape[0] or r.shape[0] < 1:
            raise DemInputError(f"template needs centers (n, 3) and radii (n,) with n >= 1; "
                                f"got shapes {c.shape} and {r.shape}")
        if not np.all(np.isfinite(c)) or not np.all(np.isfinite(r)) or np.any(r <= 0):
            raise DemInputError("template sphere radii must be finite and > 0, centres finite")
        if r.shape[0] > 1:
            # the union must be one piece: every sphere overlaps or touches the rest
            d = np.linalg.norm(c[:, None] - c[None], axis=2)
            link = d <= (r[:, None] + r[None]) * (1 + 1e-12)
            seen = {0}
            todo = [0]
            while todo:
                k = todo.pop()
                for j in np.flatnonzero(link[k]):
                    if j not in seen:
                        seen.add(int(j))
                        todo.append(int(j))
            if len(seen) < r.shape[0]:
                raise DemInputError("template spheres do not form one connected body: "
                                    "every sphere must overlap or touch another")
        vol, _, com, _ = union_mass_properties(c, r)
        self.sphere_centers = c - com
        self.sphere_radii = r.copy()
        self.volume = float(vol)
        if seed_volume is not None and not float(seed_volume) > 0:
            raise DemInputError(f"seed_volume = {seed_volume!r} must be > 0 (m^3)")
        self.seed_volume = float(seed_volume) if seed_volume is not None else self.volume
        self.name = name
        self.fit_error: dict[str, float] = {}

    @property
    def n_spheres(self) -> int:
        return int(self.sphere_radii.shape[0])

    @property
    def bounding_radius(self) -> float:
        """Largest distance from the centre of mass to a member's surface at scale 1, m."""
        return float((np.linalg.norm(self.sphere_centers, axis=1) + self.sphere_radii).max())

    @property
    def extents(self) -> np.ndarray:
        """Full extent of the union along the body axes x, y, z, m."""
        hi = (self.sphere_centers + self.sphere_radii[:, None]).max(axis=0)
        lo = (self.sphere_centers - self.sphere_radii[:, None]).min(axis=0)
        return hi - lo

    def mass_properties(self, density: float, keep_seed_mass: bool = False):
        """(mass kg, centre of mass (3,) m, inertia tensor about it (3, 3) kg m^2) of the
        union at scale 1, body frame.  keep_seed_mass: scale the density so that the mass is
        that of the real seed (density * seed_volume), as Study A raised 954 to 1063 kg/m^3."""
        if not float(density) > 0:
            raise DemInputError(f"density = {density!r} must be > 0 (kg/m^3)")
        rho = self.compensated_density(density) if keep_seed_mass else float(density)
        _, m, com, inertia = union_mass_properties(self.sphere_centers, self.sphere_radii, rho)
        return m, com, inertia

    def compensated_density(self, density: float) -> float:
        """Particle density (kg/m^3) that gives the union the mass of the real seed."""
        return float(density) * self.seed_volume / self.volume

    def __repr__(self):
        return (f"SeedTemplate({self.name}, {self.n_spheres} spheres, union volume "
                f"{self.volume * 1e9:.4g} mm^3, seed volume {self.seed_volume * 1e9:.4g} mm^3)")

    # ------------------------------------------------------------------ builders
    @classmethod
    def ellipsoid(cls, length: float, width: float, thickness: float, n_spheres: int,
                  seed_volume: float | None = None) -> "SeedTemplate":
        """Fill the ellipsoid of axes length x width x thickness (m; L >= W >= T not
        required, but L must be the longest) with n_spheres overlapping spheres.

        Centres: evenly along the length, or (n > 3) the k-means centres of a fine grid of
        points inside the ellipsoid, whichever fits the axes better.  Radii: the largest
        sphere inside the ellipsoid at each centre, times a common factor.  Two numbers
        are then solved for: a stretch of the centres along the length and the radius
        factor, so that the union has the ellipsoid's volume and its length.  The
        remaining misfit is in ``fit_error``: relative volume error and relative error
        of each axis.  ``seed_volume`` defaults to the SPEC's seed volume formula of the
        axes (the measured grain the template stands for; smaller than the ellipsoid's).
        """
        for nm, v in (("length", length), ("width", width), ("thickness", thickness)):
            if not (isinstance(v, (int, float, np.floating)) and math.isfinite(v) and v > 0):
                raise DemInputError(f"seed {nm} = {v!r} must be a finite number > 0 (m)")
        if width > length or thickness > length:
            raise DemInputError(f"seed length {length} must be the longest axis (width {width}, "
                                f"thickness {thickness}, m)")
        if int(n_spheres) != n_spheres or n_spheres < 1:
            raise DemInputError(f"n_spheres = {n_spheres!r} must be an integer >= 1")
        n = int(n_spheres)
        if n > 2000:
            raise DemInputError(f"n_spheres = {n} is too many for a template (1 to 2000)")
        ax = np.array([length, width, thickness], float) / 2.0
        v_ell = 4.0 / 3.0 * math.pi * ax.prod()
        if seed_volume is None:
            seed_volume = seed_volume_of_axes(length, width, thickness)
        if n == 1:
            r = float(np.cbrt(ax.prod()))
            t = cls(np.zeros((1, 3)), [r], seed_volume, name="ellipsoid-1")
        else:
            c, r = _fitted_fill(tuple(float(a) for a in ax), n)
            t = cls(c, r, seed_volume, name=f"ellipsoid-{n}")
        ext = t.extents
        t.fit_error = {
            "volume": t.volume / v_ell - 1.0,
            "length": ext[0] / (2 * ax[0]) - 1.0,
            "width": ext[1] / (2 * ax[1]) - 1.0,
            "thickness": ext[2] / (2 * ax[2]) - 1.0,
        }
        return t


def seed_volume_of_axes(length, width, thickness) -> float:
    try:
        return float(seed_volume(length, width, thickness))
    except ValueError as e:
        raise DemInputError(str(e)) from None


@lru_cache(maxsize=64)
def _fitted_fill(ax, n):
    """Centres and radii (m) of the best of two layouts of n spheres in the ellipsoid of
    semi-axes ax: along the length (the natural layout for few spheres), and k-means
    centres in 3-D (n > 3); the better is the one whose largest axis error is smaller."""
    ax = np.asarray(ax)
    v_ell = 4.0 / 3.0 * math.pi * ax.prod()
    layouts = [np.column_stack([np.linspace(-ax[0], ax[0], n + 2)[1:-1], np.zeros(n), np.zeros(n)])]
    if n > 3:
        layouts.append(_kmeans_centres(ax, n))
    best = None
    for centers in layouts:
        c, r = _fit_layout(ax, centers, _inscribed_radius(ax, centers), v_ell)
        hi = (c + r[:, None]).max(axis=0)
        lo = (c - r[:, None]).min(axis=0)
        err = np.abs((hi - lo) / (2 * ax) - 1.0).max()
        if best is None or err < best[0]:
            best = (err, c, r)
    return best[1], best[2]


def _fit_layout(ax, centers, base, v_ell):
    """Stretch the centres along x and scale the radii so that the union has the
    ellipsoid's volume v_ell and its length 2 ax[0]."""
    from scipy.optimize import brentq

    def build(stretch, s):
        c = centers.copy()
        c[:, 0] *= stretch
        return c, base * s

    def vol(stretch, s, fine=False):
        c, r = build(stretch, s)
        nt, npf = (48, 96) if fine else (16, 32)
        return union_mass_properties(c, r, 1.0, nt, npf)[0]

    stretch, s = 1.0, 1.0
    for _ in range(8):
        s = brentq(lambda q: vol(stretch, q) - v_ell, 0.2, 5.0, xtol=1e-6)
        r = base * s
        k = np.argmax(np.abs(centers[:, 0] * stretch) + r)
        new = stretch
        if abs(centers[k, 0]) > 1e-12 * ax[0]:
            new = max((ax[0] - r[k]) / abs(centers[k, 0]), 0.05)
        # the spheres must stay one body: shorten the layout until each overlaps the next
        while not _connected(*build(new, s)) and new > 0.05:
            new *= 0.98
        done = abs(new - stretch) < 1e-6
        stretch = new
        if done:
            break
    s = brentq(lambda q: vol(stretch, q, fine=True) - v_ell, 0.2, 5.0, xtol=1e-9)
    while not _connected(*build(stretch, s)) and stretch > 0.05:
        stretch *= 0.98
        s = brentq(lambda q: vol(stretch, q, fine=True) - v_ell, 0.2, 5.0, xtol=1e-9)
    return build(stretch, s)


def _connected(c, r, overlap=0.05):
    """True if the spheres form one body, each pair link overlapping by >= overlap * r_min."""
    d = np.linalg.norm(c[:, None] - c[None], axis=2)
    link = d <= (r[:, None] + r[None]) - overlap * np.minimum(r[:, None], r[None])
    seen, todo = {0}, [0]
    while todo:
        k = todo.pop()
        for j in np.flatnonzero(link[k]):
            if int(j) not in seen:
                seen.add(int(j))
                todo.append(int(j))
    return len(seen) == len(r)


def _kmeans_centres(ax, n):
    """k-means centres (n, 3) of a regular grid of points inside the ellipsoid of semi-axes
    ax; deterministic (fixed seed), sorted."""
    from sklearn.cluster import KMeans

    m = 36
    g = [np.linspace(-a, a, m) for a in ax]
    X, Y, Z = np.meshgrid(*g, indexing="ij")
    P = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])
    P = P[((P / ax) ** 2).sum(axis=1) <= 1.0]
    c = KMeans(n_clusters=n, n_init=4, random_state=0).fit(P).cluster_centers_
    order = np.lexsort((c[:, 2], c[:, 1], c[:, 0]))
    return c[order]


def _inscribed_radius(ax, centers):
    """Distance from each centre to the ellipsoid surface (sampled densely), m."""
    u, _ = _directions(64, 128)
    S = u * ax                                   # points on the surface
    d = np.linalg.norm(centers[:, None, :] - S[None, :, :], axis=2)
    return d.min(axis=1)
