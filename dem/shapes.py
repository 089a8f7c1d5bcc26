"""Seed shapes: the volume of a seed from its three axes, and axes scaled to a volume.

The volume formula is the one both cotton-seed studies use (see docs/sources.md), commonly
attributed to Jain & Bal (1997) for seeds whose outline is close to a prolate spheroid with a
flattened cross-section:

    V = pi * B**2 * L**2 / (6 * (2 L - B)),   B = sqrt(W * T)

with L the length, W the width and T the thickness.  Any consistent length unit works: the
volume comes out in that unit cubed.  The formula is homogeneous of degree 3 in the axes
(B is of degree 1), which is what :func:`scale_axes_to_volume` uses.

Seed templates (multi-sphere fills of an (L, W, T) outline, their union mass properties)
are in :mod:`dem.templates`; ``dem.SeedTemplate`` is re-exported at the package level.
"""
from __future__ import annotations

import numpy as np

__all__ = ["seed_volume", "scale_axes_to_volume"]


def _positive_axes(length, width, thickness):
    L = np.asarray(length, dtype=float)
    W = np.asarray(width, dtype=float)
    T = np.asarray(thickness, dtype=float)
    for name, a in (("length", L), ("width", W), ("thickness", T)):
        if not np.all(np.isfinite(a)) or np.any(a <= 0.0):
            raise ValueError(f"seed {name} must be finite and > 0, got {a!r}")
    return L, W, T


def seed_volume(length, width, thickness):
    """Seed volume ``pi B^2 L^2 / (6 (2L - B))`` with ``B = sqrt(W T)``.

    Scalars or arrays (broadcast); the result has the unit of the axes cubed.  For a sphere
    (L = W = T = d) it gives pi d^3 / 6.  ``2L - B > 0`` holds whenever L >= W, T, the
    usual ordering of seed axes; a negative or zero denominator raises ValueError.
    """
    L, W, T = _positive_axes(length, width, thickness)
    B = np.sqrt(W * T)
    denom = 2.0 * L - B
    if np.any(denom <= 0.0):
        raise ValueError("seed volume formula needs 2 L > sqrt(W T); check that length is the longest axis")
    V = np.pi * B**2 * L**2 / (6.0 * denom)
    return float(V) if V.ndim == 0 else V


def scale_axes_to_volume(length, width, thickness, volume):
    """Axes (L, W, T) scaled by one common factor so that :func:`seed_volume` equals ``volume``.

    The shape (the ratios W/L and T/L) is kept; the factor is (volume / V(L, W, T))^(1/3)
    because the formula is homogeneous of degree 3.  Arrays broadcast, so a sample of
    volumes drawn from a distribution turns a mean seed into a population of seeds.
    """
    L, W, T = _positive_axes(length, width, thickness)
    Vt = np.asarray(volume, dtype=float)
    if not np.all(np.isfinite(Vt)) or np.any(Vt <= 0.0):
        raise ValueError(f"target volume must be finite and > 0, got {Vt!r}")
    k = np.cbrt(Vt / seed_volume(L, W, T))
    out = (L * k, W * k, T * k)
    if np.ndim(k) == 0:
        return tuple(float(a) for a in out)
    return out
