"""Particle factories: sizes from a distribution, seed volumes and orientations for clumps,
non-overlapping random placement in a box or a cylinder, lattices.  Pour by running the simulation; see Simulation.run_until_settled.

Every random choice takes a seed from the caller.  Lengths in metres.
"""
from __future__ import annotations

import math

import numpy as np

from dem.errors import DemInputError
from dem.kernels import placement as _pl


def normal_radii(n: int, mean: float, sd: float, seed: int, clip: float = 3.0) -> np.ndarray:
    """n radii from a normal distribution (m), truncated at +/- clip sd by resampling."""
    if n < 1:
        raise DemInputError(f"n = {n} must be >= 1")
    if not mean > 0 or sd < 0 or not clip > 0:
        raise DemInputError(f"need mean > 0, sd >= 0, clip > 0; got mean={mean}, sd={sd}, clip={clip}")
    if mean - clip * sd <= 0:
        raise DemInputError(f"mean - clip*sd = {mean - clip * sd:g} m must stay > 0")
    rng = np.random.default_rng(seed)
    r = rng.normal(mean, sd, n)
    while True:
        bad = np.abs(r - mean) > clip * sd
        if not bad.any():
            return r
        r[bad] = rng.normal(mean, sd, int(bad.sum()))


def seed_volumes(n: int, mean_volume: float, sd_volume: float, seed: int,
                 truncate: float = 3.0) -> np.ndarray:
    """n seed volumes (m^3) from a normal distribution truncated at +/- `truncate` sd
    (scipy.stats.truncnorm, so the truncation is exact, not by clipping)."""
    from scipy.stats import truncnorm

    if int(n) != n or n < 1:
        raise DemInputError(f"n = {n!r} must be an integer >= 1")
    for nm, v in (("mean_volume", mean_volume), ("sd_volume", sd_volume), ("truncate", truncate)):
        if not (isinstance(v, (int, float, np.floating)) and math.isfinite(v)):
            raise DemInputError(f"{nm} = {v!r} must be a finite number")
    if not mean_volume > 0:
        raise DemInputError(f"mean_volume = {mean_volume!r} must be > 0 (m^3)")
    if sd_volume < 0:
        raise DemInputError(f"sd_volume = {sd_volume!r} must be >= 0 (m^3)")
    if not truncate > 0:
        raise DemInputError(f"truncate = {truncate!r} must be > 0 (standard deviations)")
    if sd_volume == 0:
        return np.full(int(n), float(mean_volume))
    lo = max(-float(truncate), -mean_volume / sd_volume * (1 - 1e-9))
    if mean_volume - truncate * sd_volume <= 0:
        raise DemInputError(
            f"mean_volume - truncate * sd_volume = {mean_volume - truncate * sd_volume:.4g} m^3: "
            f"the truncation leaves non-positive volumes; use truncate < {mean_volume / sd_volume:.4g}")
    rng = np.random.default_rng(seed)
    return truncnorm.rvs(lo, float(truncate), loc=mean_volume, scale=sd_volume, size=int(n),
                         random_state=rng)


def seed_scales(n: int, mean_volume: float, sd_volume: float, seed: int,
                truncate: float = 3.0) -> np.ndarray:
    """Linear scale factors s = (V / mean_volume)^(1/3) of n seeds whose volumes V follow
    the truncated normal distribution of :func:`seed_volumes`: a template at scale 1 is the
    mean seed (the measured axes), so that scaled copies have the measured volume spread."""
    return np.cbrt(seed_volumes(n, mean_volume, sd_volume, seed, truncate) / mean_volume)


def random_orientations(n: int, seed: int) -> np.ndarray:
    """n uniformly distributed random orientations as unit quaternions (w, x, y, z)."""
    from scipy.spatial.transform import Rotation

    if int(n) != n or n < 1:
        raise DemInputError(f"n = {n!r} must be an integer >= 1")
    q = Rotation.random(int(n), random_state=np.random.default_rng(seed)).as_quat(scalar_first=True)
    return q * np.where(q[:, :1] < 0, -1.0, 1.0)


def _radii(n, radii):
    r = np.broadcast_to(np.asarray(radii, float), (n,)).copy() if np.ndim(radii) == 0 \
        else np.asarray(radii, float).reshape(-1)
    if r.shape != (n,) or not np.all(r > 0):
        raise DemInputError(f"radii must be > 0 with shape ({n},) or one number")
    return r


def _place(kind, g, lo, hi, n, radii, seed, gap, max_attempts, what):
    r = _radii(n, radii)
    pos, placed = _pl.random_sequential(kind, np.asarray(g, float), np.asarray(lo, float),
                                        np.asarray(hi, float), r, float(gap), int(seed),
                                        int(max_attempts))
    if placed < n:
        vol = (4 / 3 * math.pi * r ** 3).sum()
        raise DemInputError(
            f"{what}: only {placed} of {n} spheres fit without overlap after {max_attempts} "
            f"attempts each (solid volume {vol:.3g} m^3); enlarge the region or reduce n")
    return pos


def random_in_box(n: int, radii, lo, hi, seed: int, gap: float = 0.0,
                  max_attempts: int = 2000) -> np.ndarray:
    """Random non-overlapping centres (n, 3) of spheres inside the box lo..hi (m)."""
    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    if lo.shape != (3,) or hi.shape != (3,) or np.any(hi <= lo):
        raise DemInputError(f"box corners must be 3 numbers each with hi > lo; got {lo}, {hi}")
    return _place(_pl.BOX, np.concatenate([lo, hi]), lo, hi, n, radii, seed, gap, max_attempts,
                  "random_in_box")


def random_in_cylinder(n: int, radii, center, radius: float, z0: float, z1: float, seed: int,
                       gap: float = 0.0, max_attempts: int = 2000) -> np.ndarray:
    """Random non-overlapping centres (n, 3) inside a vertical cylinder (m)."""
    cx, cy = float(center[0]), float(center[1])
    if not radius > 0 or not z1 > z0:
        raise DemInputError(f"cylinder needs radius > 0 and z1 > z0; got {radius}, {z0}, {z1}")
    lo = np.array([cx - radius, cy - radius, z0])
    hi = np.array([cx + radius, cy + radius, z1])
    return _place(_pl.CYLINDER, np.array([cx, cy, radius, z0, z1, 0.0]), lo, hi, n, radii, seed,
                  gap, max_attempts, "random_in_cylinder")


def lattice_in_box(lo, hi, spacing: float, n: int | None = None) -> np.ndarray:
    """Simple-cubic lattice points inside the box (a margin of spacing/2 to each face),
    filled layer by layer from the bottom; the first n if n is given."""
    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    if not spacing > 0:
        raise DemInputError(f"spacing = {spacing} must be > 0")
    axes = [np.arange(lo[d] + spacing / 2, hi[d] - spacing / 2 + 1e-12, spacing) for d in range(3)]
    z, y, x = np.meshgrid(axes[2], axes[1], axes[0], indexing="ij")
    pts = np.column_stack([x.ravel(), y.ravel(), z.ravel()])
    if n is not None:
        if n > len(pts):
            raise DemInputError(f"the lattice holds {len(pts)} points, {n} asked for")
        pts = pts[:n]
    return pts
