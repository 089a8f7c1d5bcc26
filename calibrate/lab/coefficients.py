"""Contact coefficients of a pair from single tests: drop heights to restitution, tilt
angles to friction.
"""
from __future__ import annotations

import numpy as np

from calibrate.errors import UserError


def restitution_from_heights(drop_height, rebound_height, *, where=None):
    """e = sqrt(h / H) per repeat; ``where(i, column)`` names a bad row in the message."""
    H = np.asarray(drop_height, float)
    h = np.asarray(rebound_height, float)
    where = where or (lambda i, c: f"row {i + 1}, column '{c}'")
    for i in np.flatnonzero(H <= 0):
        raise UserError(f"{where(i, 'drop_height_mm')}: drop height {H[i]:g} must be > 0")
    for i in np.flatnonzero(h < 0):
        raise UserError(f"{where(i, 'rebound_height_mm')}: rebound height {h[i]:g} must be >= 0")
    for i in np.flatnonzero(h > H):
        raise UserError(f"{where(i, 'rebound_height_mm')}: rebound {h[i]:g} is above the drop "
                        f"height {H[i]:g}; e = sqrt(h/H) must not exceed 1")
    return np.sqrt(h / H)


def friction_from_angles(angle_deg, *, where=None, column="angle_deg"):
    """mu = tan(theta) of the tilt angle at which the sample slides (or starts to roll).

    For rolling, tan(theta) is the coefficient both studies report as "rolling friction";
    in a constant-torque rolling model it is the value that holds a seed at that tilt.
    """
    a = np.asarray(angle_deg, float)
    where = where or (lambda i, c: f"row {i + 1}, column '{c}'")
    for i in np.flatnonzero((a <= 0) | (a >= 90)):
        raise UserError(f"{where(i, column)}: angle {a[i]:g} deg is outside (0, 90)")
    return np.tan(np.radians(a))
