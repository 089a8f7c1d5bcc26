"""Tangential-force slot: njit sub-laws with contact history.

Signature of every tangential law:

    law(hist, k, nx, ny, nz, vtx, vty, vtz, delta, r_eff, m_eff, g_eff, damp, mu, fn, dt)
        -> (ftx, fty, ftz)

hist is a (M, 3) float64 array of accumulated tangential displacement (m) and k the row of
this contact; (nx, ny, nz) the unit normal from j to i; vt the tangential relative velocity
of i's contact point with respect to j's (m/s); g_eff the effective shear modulus G* (Pa); damp the pair's tangential damping factor
-2 sqrt(5/6) beta sqrt(8 G*), precomputed per pair of materials;
mu the sliding friction coefficient; fn the normal force used for the Coulomb cap (N).
The force returned acts on i.

Source: docs/sources.md (tangential spring S_t = 8 G* sqrt(R* delta), damping, Coulomb
cap); the history is rotated into the current tangent plane each step, keeping its length,
as LIGGGHTS' tangential_model_history.h does, so that a rotating contact frame does not
create or lose spring energy.
"""
import math

from numba import njit


@njit(cache=True, error_model="numpy", inline="always")
def history(hist, k, nx, ny, nz, vtx, vty, vtz, delta, r_eff, m_eff, g_eff, damp, mu, fn, dt):
    """Mindlin no-slip tangential spring with history, viscous damping and Coulomb cap.

    F_t = -S_t xi - gamma_t v_t, capped at |F_t| <= mu max(F_n, 0); while sliding the
    friction force is exactly mu F_n along the trial force, and the stored displacement is
    reset to xi = -F_t / S_t.
    """
    sx = hist[k, 0]
    sy = hist[k, 1]
    sz = hist[k, 2]
    # rotate the stored displacement into the current tangent plane, keeping its length:
    # project, then rescale by sqrt(|s|^2 / |p|^2) = sqrt(1 + x), x = sn^2 / |p|^2.  In a bed
    # at rest x is below 1e-16 (the rescale would not change a bit): skip its division there;
    # for small turns 1 + x/2 - x^2/8 is exact to rounding (error x^3/16 for x < 1e-4).
    sn = sx * nx + sy * ny + sz * nz
    if sn != 0.0:
        s2 = sx * sx + sy * sy + sz * sz
        sx -= sn * nx
        sy -= sn * ny
        sz -= sn * nz
        sn2 = sn * sn
        if sn2 > 1e-16 * s2:
            p2 = sx * sx + sy * sy + sz * sz
            if p2 > 0.0:
                x = sn2 / p2
                scale = 1.0 + x * (0.5 - 0.125 * x) if x < 1e-4 else math.sqrt(1.0 + x)
                sx *= scale
                sy *= scale
                sz *= scale
    sx += vtx * dt
    sy += vty * dt
    sz += vtz * dt
    sqrt_rd = math.sqrt(r_eff * delta)
    kt = 8.0 * g_eff * sqrt_rd
    gamma = damp * math.sqrt(sqrt_rd * m_eff)       # = -2 sqrt(5/6) beta sqrt(S_t m*)
    # Coulomb cap on the whole tangential force, spring and dashpot together (a dashpot
    # alone could exceed mu F_n at the first instants of a fast oblique impact); no friction
    # under a tensile (damping-pulled) normal force.  A branch, not a select: most contacts
    # stick, and the select would pay a square root and a division for every one of them.
    fx = -kt * sx - gamma * vtx
    fy = -kt * sy - gamma * vty
    fz = -kt * sz - gamma * vtz
    f2 = fx * fx + fy * fy + fz * fz
    cap = mu * max(fn, 0.0)
    if f2 > cap * cap:          # sliding: the spring carries the capped force, no dashpot
        ratio = cap / math.sqrt(f2)
        fx *= ratio
        fy *= ratio
        fz *= ratio
        inv_kt = 1.0 / kt
        sx = -fx * inv_kt
        sy = -fy * inv_kt
        sz = -fz * inv_kt
    hist[k, 0] = sx
    hist[k, 1] = sy
    hist[k, 2] = sz
    return fx, fy, fz


@njit(cache=True, error_model="numpy", inline="always")
def frictionless(hist, k, nx, ny, nz, vtx, vty, vtz, delta, r_eff, m_eff, g_eff, damp, mu, fn, dt):
    """No tangential force (frictionless contacts)."""
    return 0.0, 0.0, 0.0


TANGENTIAL_LAWS = {"history": "history", "none": "frictionless"}
