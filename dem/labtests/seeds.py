"""Seed populations for the lab tests: sizes, orientations, loose placement, insertion.

A lab test fills its device with seeds the way the lab pours them: a population of seeds
whose volumes follow the measured normal distribution (truncated at ``truncate`` sd), with
random orientations, placed without overlap in a loose column inside the device, then left
to fall and settle.  This module does the population and the placement; the tests do the
rest.

Seed model (``n_spheres``):

* ``n_spheres >= 2``: rigid multi-sphere seeds (clumps) from
  ``dem.SeedTemplate.ellipsoid(length, width, thickness, n_spheres)``, added with
  ``Simulation.add_clumps``.
* ``n_spheres == 1``: one sphere per seed (``add_spheres``) of the volume of the same
  ellipsoid, pi L W T / 6, which is the volume every multi-sphere template fills; so
  ``n_spheres`` changes the shape, not the size or the mass of a seed.

Mass.  ``keep_seed_mass=False`` (the default): mass = density x the volume of the model
seed (the ellipsoid).  ``True``: mass = density x the formula volume of SPEC,
pi B^2 L^2 / (6 (2L - B)), which is 0.67 of the ellipsoid's.  The data favour the first:
Study B's 1000-seed mass over its density, 88.14 g / 979.3 kg/m^3 = 90.0 mm^3 a seed, is
the ellipsoid's 89.6 mm^3 and not the formula's 59.15 mm^3.  With ``True`` the clumps are
lighter than their volume says (particle density 0.67 of the input), and 100 g of Study A's
seed no longer fits its 150 mm cylinder (the settled fill of 1,395 such seeds is 166 mm).

Which one runs is decided only by ``n_spheres``; :func:`clumps_available` says whether the
engine has clumps, and asking for ``n_spheres >= 2`` without them is a
:class:`~dem.errors.DemInputError` (nothing is substituted silently).

Placement checks every member sphere against every member sphere already placed (random
sequential addition, njit): randomly oriented five-sphere seeds go in at a solid fraction of
0.2 where their bounding spheres (radius 4.66 mm for Study A's seed, 3.8 times the seed's
volume) would stop near 0.08, so the column of loose seeds is 2.5 times shorter and the
fall cheaper.

Lengths in metres, volumes in m^3, masses in kg.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numba import njit

from dem.errors import DemInputError
from dem.labtests.settings import _check, _check_int
from dem.shapes import seed_volume

BOX = 0
CYLINDER = 1


def clumps_available() -> bool:
    """True when the engine has multi-sphere seeds (``dem.SeedTemplate`` and
    ``Simulation.add_clumps``)."""
    import dem
    from dem.simulation import Simulation

    return hasattr(dem, "SeedTemplate") and hasattr(Simulation, "add_clumps")


class SphereSeedTemplate:
    """The one-sphere seed: a sphere of the volume of the (L, W, T) ellipsoid, with the
    attributes of a multi-sphere template (body frame at its centre); ``seed_volume`` is the
    formula volume of SPEC."""

    def __init__(self, length: float, width: float, thickness: float):
        self.seed_volume = float(seed_volume(length, width, thickness))
        self.volume = math.pi * length * width * thickness / 6.0
        r = (3.0 * self.volume / (4.0 * math.pi)) ** (1.0 / 3.0)
        self.sphere_centers = np.zeros((1, 3))
        self.sphere_radii = np.array([r])
        self.bounding_radius = r
        self.n_spheres = 1


@dataclass(frozen=True)
class SeedModel:
    """How seeds are modelled: mean axes (m), the volume distribution (m^3), spheres per seed.

    length, width, thickness: axes of the mean seed (scale 1); volume_mean, volume_sd: the
    measured normal distribution of seed volumes, truncated at ``truncate`` sd; each seed is
    the mean seed scaled by s = (V / volume_mean)^(1/3).  n_spheres: 1 (one sphere of the
    ellipsoid's volume) or >= 2 (rigid multi-sphere seed).  keep_seed_mass: seed mass =
    density x formula volume (True) or density x the model seed's volume (False).
    """

    length: float
    width: float
    thickness: float
    volume_mean: float
    volume_sd: float
    n_spheres: int = 5
    truncate: float = 3.0
    keep_seed_mass: bool = False

    def validate(self, test: str) -> "SeedModel":
        _check(test, "seed_length", self.length, 0.0, unit="m")
        _check(test, "seed_width", self.width, 0.0, self.length, hi_open=False, unit="m")
        _check(test, "seed_thickness", self.thickness, 0.0, self.width, hi_open=False, unit="m")
        _check(test, "seed_volume_mean", self.volume_mean, 0.0, unit="m^3")
        _check(test, "seed_volume_sd", self.volume_sd, 0.0, lo_open=False, unit="m^3")
        _check(test, "volume_truncate", self.truncate, 0.0, 6.0, unit="sd")
        if self.volume_mean - self.truncate * self.volume_sd <= 0:
            raise DemInputError(
                f"{test}: seed_volume_mean - volume_truncate * seed_volume_sd = "
                f"{self.volume_mean - self.truncate * self.volume_sd:.4g} m^3 must stay > 0 "
                "(lower volume_truncate or seed_volume_sd)")
        _check_int(test, "n_spheres", self.n_spheres, 1, 40)
        if self.keep_seed_mass and self.n_spheres == 1:
            raise DemInputError(f"{test}: keep_seed_mass = True needs multi-sphere seeds; allowed "
                                "with n_spheres = 1: False")
        if self.n_spheres > 1 and not clumps_available():
            raise DemInputError(
                f"{test}: n_spheres = {self.n_spheres} needs multi-sphere seeds (dem.SeedTemplate, "
                "Simulation.add_clumps), which this engine does not have; allowed here: n_spheres = 1")
        self.template(test)          # a template that cannot be built is a bad setting
        return self

    @property
    def max_scale(self) -> float:
        return ((self.volume_mean + self.truncate * self.volume_sd) / self.volume_mean) ** (1.0 / 3.0)

    @property
    def largest_length(self) -> float:
        """Length of the largest seed the distribution can draw (m)."""
        return self.length * self.max_scale

    def template(self, test: str = "lab test"):
        """The template of a seed at scale 1 (built once per model)."""
        if self.n_spheres == 1:
            return SphereSeedTemplate(self.length, self.width, self.thickness)
        return _clump_template(self.length, self.width, self.thickness, self.n_spheres, test)


@lru_cache(maxsize=32)
def _clump_template(length, width, thickness, n_spheres, test):
    import dem

    try:
        return dem.SeedTemplate.ellipsoid(length=length, width=width, thickness=thickness,
                                          n_spheres=n_spheres)
    except DemInputError as exc:
        raise DemInputError(f"{test}: n_spheres = {n_spheres} gives no usable seed template for "
                            f"axes {length:.4g} x {width:.4g} x {thickness:.4g} m ({exc}); try "
                            "another n_spheres") from None


def sub_seeds(seed: int, k: int) -> list[int]:
    """k independent integer seeds derived from the caller's seed (reproducible)."""
    if isinstance(seed, bool) or int(seed) != seed or int(seed) < 0:   # exact for 64-bit seeds
        raise DemInputError(f"seed = {seed!r} must be an integer >= 0")
    ss = np.random.SeedSequence(int(seed))
    return [int(c.generate_state(1, np.uint32)[0]) for c in ss.spawn(k)]


def draw_scales(model: SeedModel, n: int, seed: int) -> np.ndarray:
    """n linear scale factors s = (V / volume_mean)^(1/3), V normal, truncated at +/- truncate sd."""
    import dem

    if hasattr(dem.factory, "seed_scales"):
        return np.asarray(dem.factory.seed_scales(n, mean_volume=model.volume_mean,
                                                  sd_volume=model.volume_sd, seed=seed,
                                                  truncate=model.truncate), float)
    rng = np.random.default_rng(seed)
    v = rng.normal(model.volume_mean, model.volume_sd, n)
    while True:
        bad = np.abs(v - model.volume_mean) > model.truncate * model.volume_sd
        if not bad.any():
            break
        v[bad] = rng.normal(model.volume_mean, model.volume_sd, int(bad.sum()))
    return np.cbrt(v / model.volume_mean)


def draw_orientations(n: int, seed: int) -> np.ndarray:
    """n uniformly random unit quaternions (w, x, y, z)."""
    import dem

    if hasattr(dem.factory, "random_orientations"):
        return np.asarray(dem.factory.random_orientations(n, seed=seed), float)
    rng = np.random.default_rng(seed)          # Shoemake's method
    u1, u2, u3 = rng.random((3, n))
    a, b = np.sqrt(1.0 - u1), np.sqrt(u1)
    return np.column_stack([b * np.cos(2 * np.pi * u3), a * np.sin(2 * np.pi * u2),
                            a * np.cos(2 * np.pi * u2), b * np.sin(2 * np.pi * u3)])


def n_members(template) -> int:
    """Spheres per seed of a template."""
    return int(len(template.sphere_radii))


def seed_masses(template, scales: np.ndarray, density: float, keep_seed_mass: bool = False) -> np.ndarray:
    """Mass of each seed (kg): density x model volume x s^3 (x formula volume if
    keep_seed_mass)."""
    v = template.seed_volume if keep_seed_mass else template.volume
    return density * v * np.asarray(scales) ** 3


# --------------------------------------------------------------------------------------
# placement (random sequential addition of rigid bodies, member against member)

@njit(cache=True, error_model="numpy")
def _in_region(kind, g, r, x, y, z):
    if kind == BOX:
        return (g[0] + r <= x <= g[3] - r and g[1] + r <= y <= g[4] - r
                and g[2] + r <= z <= g[5] - r)
    return math.hypot(x - g[0], y - g[1]) <= g[2] - r and g[3] + r <= z <= g[4] - r


@njit(cache=True, error_model="numpy")
def _place_bodies(kind, g, lo, hi, offsets, radii, quats, scales, gap, seed, max_attempts):
    """Centres (n, 3) of rigid bodies (member offsets (k, 3) and radii (k,) in the body frame,
    rotated by quats (n, 4) and scaled by scales (n,)) placed one by one at uniform random
    points of the region with every member inside it and no member closer than `gap` to a
    member of another body; returns (centres, number placed)."""
    np.random.seed(seed)
    n = quats.shape[0]
    k = radii.shape[0]
    rmax = radii.max() * scales.max()
    rmin = radii.min() * scales.min()
    cs = 2.0 * rmax + gap
    dims = np.empty(3, np.int64)
    for d in range(3):
        dims[d] = max(1, int((hi[d] - lo[d]) / cs) + 1)
    head = np.full(dims[0] * dims[1] * dims[2], -1, np.int64)
    nxt = np.full(n * k, -1, np.int64)
    mpos = np.zeros((n * k, 3))
    mrad = np.zeros(n * k)
    cen = np.zeros((n, 3))
    w = np.zeros((k, 3))
    rr = np.zeros(k)
    cand = np.zeros((k, 3))
    for b in range(n):
        qw, qx, qy, qz = quats[b, 0], quats[b, 1], quats[b, 2], quats[b, 3]
        qn = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        qw /= qn
        qx /= qn
        qy /= qn
        qz /= qn
        R00 = 1 - 2 * (qy * qy + qz * qz)
        R01 = 2 * (qx * qy - qz * qw)
        R02 = 2 * (qx * qz + qy * qw)
        R10 = 2 * (qx * qy + qz * qw)
        R11 = 1 - 2 * (qx * qx + qz * qz)
        R12 = 2 * (qy * qz - qx * qw)
        R20 = 2 * (qx * qz - qy * qw)
        R21 = 2 * (qy * qz + qx * qw)
        R22 = 1 - 2 * (qx * qx + qy * qy)
        s = scales[b]
        for j in range(k):
            ox, oy, oz = offsets[j, 0], offsets[j, 1], offsets[j, 2]
            w[j, 0] = s * (R00 * ox + R01 * oy + R02 * oz)
            w[j, 1] = s * (R10 * ox + R11 * oy + R12 * oz)
            w[j, 2] = s * (R20 * ox + R21 * oy + R22 * oz)
            rr[j] = s * radii[j]
        ok = False
        for attempt in range(max_attempts):
            x = lo[0] + rmin + (hi[0] - lo[0] - 2 * rmin) * np.random.random()
            y = lo[1] + rmin + (hi[1] - lo[1] - 2 * rmin) * np.random.random()
            z = lo[2] + rmin + (hi[2] - lo[2] - 2 * rmin) * np.random.random()
            clear = True
            for j in range(k):
                cand[j, 0] = x + w[j, 0]
                cand[j, 1] = y + w[j, 1]
                cand[j, 2] = z + w[j, 2]
                if not _in_region(kind, g, rr[j], cand[j, 0], cand[j, 1], cand[j, 2]):
                    clear = False
                    break
            if not clear:
                continue
            for j in range(k):
                px, py, pz = cand[j, 0], cand[j, 1], cand[j, 2]
                cx = min(max(int((px - lo[0]) / cs), 0), dims[0] - 1)
                cy = min(max(int((py - lo[1]) / cs), 0), dims[1] - 1)
                cz = min(max(int((pz - lo[2]) / cs), 0), dims[2] - 1)
                for ix in range(max(cx - 1, 0), min(cx + 2, dims[0])):
                    for iy in range(max(cy - 1, 0), min(cy + 2, dims[1])):
                        for iz in range(max(cz - 1, 0), min(cz + 2, dims[2])):
                            m = head[(iz * dims[1] + iy) * dims[0] + ix]
                            while m >= 0:
                                dmin = rr[j] + mrad[m] + gap
                                if ((mpos[m, 0] - px) ** 2 + (mpos[m, 1] - py) ** 2
                                        + (mpos[m, 2] - pz) ** 2) < dmin * dmin:
                                    clear = False
                                    break
                                m = nxt[m]
                            if not clear:
                                break
                        if not clear:
                            break
                    if not clear:
                        break
                if not clear:
                    break
            if clear:
                cen[b, 0] = x
                cen[b, 1] = y
                cen[b, 2] = z
                for j in range(k):
                    m = b * k + j
                    mpos[m, 0] = cand[j, 0]
                    mpos[m, 1] = cand[j, 1]
                    mpos[m, 2] = cand[j, 2]
                    mrad[m] = rr[j]
                    cx = min(max(int((cand[j, 0] - lo[0]) / cs), 0), dims[0] - 1)
                    cy = min(max(int((cand[j, 1] - lo[1]) / cs), 0), dims[1] - 1)
                    cz = min(max(int((cand[j, 2] - lo[2]) / cs), 0), dims[2] - 1)
                    c = (cz * dims[1] + cy) * dims[0] + cx
                    nxt[m] = head[c]
                    head[c] = m
                ok = True
                break
        if not ok:
            return cen, b
    return cen, n


def place_seeds(template, scales, orientations, region: str, geometry, seed: int,
                gap: float = 0.0, max_attempts: int = 20000):
    """Centres (n, 3) m of seeds placed without overlap (member spheres checked) in a region.

    region "box": geometry (x0, y0, z0, x1, y1, z1); "cylinder": (cx, cy, radius, z0, z1),
    vertical axis.  Every member sphere lies inside the region.  Returns (centres, placed);
    placed < n when the region is too full (the caller enlarges it).
    """
    g = np.asarray(geometry, float)
    if region == "box":
        kind, lo, hi = BOX, g[0:3].copy(), g[3:6].copy()
    elif region == "cylinder":
        kind = CYLINDER
        lo = np.array([g[0] - g[2], g[1] - g[2], g[3]])
        hi = np.array([g[0] + g[2], g[1] + g[2], g[4]])
        g = np.concatenate([g, [0.0]])
    else:
        raise DemInputError(f"region {region!r} must be 'box' or 'cylinder'")
    return _place_bodies(kind, g, lo, hi, np.asarray(template.sphere_centers, float),
                         np.asarray(template.sphere_radii, float),
                         np.ascontiguousarray(orientations, dtype=float),
                         np.asarray(scales, float), float(gap), int(seed), int(max_attempts))


def pour_column(template, scales, orientations, region: str, base, z0: float, seed: int,
                solid_fraction: float = 0.2, what: str = "lab test"):
    """Place seeds in a loose column above z0 over the region's cross-section.

    The column is tall enough for the seeds' volume at ``solid_fraction`` (seed volume over
    column volume); when random addition cannot place them all, the column is made 25 %
    taller and placement repeated (deterministic).  base: box (x0, y0, x1, y1) or cylinder
    (cx, cy, radius).  Returns (centres (n, 3), column top z).
    """
    n = len(scales)
    vol = float(template.volume * np.sum(np.asarray(scales) ** 3))
    if region == "box":
        x0, y0, x1, y1 = base
        area = (x1 - x0) * (y1 - y0)
    else:
        cx, cy, rad = base
        area = math.pi * rad ** 2
    height = vol / (area * solid_fraction) + 2.0 * template.bounding_radius * max(scales)
    for _ in range(12):
        z1 = z0 + height
        geom = (x0, y0, z0, x1, y1, z1) if region == "box" else (cx, cy, rad, z0, z1)
        cen, placed = place_seeds(template, scales, orientations, region, geom, seed)
        if placed == n:
            return cen, z1
        height *= 1.25
    raise DemInputError(f"{what}: could not place {n} seeds without overlap in a column of "
                        f"height {height:.3g} m; the cross-section is too small for the seeds")


def spatial_order(centres, cell: float) -> np.ndarray:
    """Permutation that sorts points by cells of size `cell` (m), layer by layer (z, then y,
    then x): neighbours in space get nearby indices, so the contact loops read nearby
    memory.  Random sequential placement gives every seed a random place in the column;
    in that order the pair loop of the 26,360-sphere seed box took 1.6 times as long."""
    c = np.floor((centres - centres.min(axis=0)) / cell).astype(np.int64)
    return np.lexsort((c[:, 0], c[:, 1], c[:, 2]))


def add_seeds(sim, material, template, centres, orientations, scales, keep_seed_mass=False):
    """Add the seeds to the simulation: clumps (n_spheres >= 2) or spheres (n_spheres == 1),
    in :func:`spatial_order` (the caller's per-seed arrays keep their order; only sums over
    seeds may be taken from them afterwards).  Returns the number of elements added."""
    scales = np.asarray(scales, float)
    order = spatial_order(np.asarray(centres, float), 2.0 * template.bounding_radius)
    centres = np.asarray(centres, float)[order]
    orientations = np.asarray(orientations, float)[order]
    scales = scales[order]
    if n_members(template) == 1:
        sim.add_spheres(material, positions=centres, radii=template.sphere_radii[0] * scales)
        return len(scales)
    sim.add_clumps(template, material, positions=centres, orientations=orientations,
                   scales=scales, keep_seed_mass=keep_seed_mass)
    return len(scales) * n_members(template)


def body_index(sim, n_seeds: int, n_elem: int) -> np.ndarray:
    """Seed (clump) index of every sphere, -1 for a free sphere (one-sphere seeds)."""
    return np.asarray(sim.sphere_clumps, np.int64)
