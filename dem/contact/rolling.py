"""Rolling-resistance slot: njit sub-laws returning a torque on each of the two bodies.

Signature of every rolling law:

    law(hroll, k, nx, ny, nz, wix, wiy, wiz, wjx, wjy, wjz, ai, aj, si, sj, r_eff,
        mu_r, eta_r, l_r, lever_kind, i_roll, fn_el, k_n, dt)
        -> (tix, tiy, tiz, tjx, tjy, tjz, m_i, m_j)

hroll is a (M, 3) float64 array of accumulated rolling torque (N m, used by the spring
model only) and k the row of this contact; w_i, w_j the angular velocities (rad/s) of i and
j (the wall's for a wall contact); a_i, a_j the distances (m) from each body's centre of mass
to the contact point (a free sphere's centre; a clump's centre of mass for a member sphere:
a multi-sphere seed is one particle); s_i, s_j the distances (m) from each sphere's own
centre to the contact point (s_j = 0 for a wall); r_eff the effective radius (m); mu_r the rolling friction coefficient; eta_r the
rolling viscous damping ratio and i_roll the equivalent rolling inertia (kg m^2, spring model
only); l_r the interaction's fixed lever (m) and lever_kind which of the type-A levers to
take (LEVER_*, :func:`constant_torque_lever` only); fn_el the
elastic normal force (N) and k_n the normal tangent stiffness (N/m).  The torque on j is
discarded for wall contacts.  m_i, m_j >= 0 (N m) are the magnitudes of a Coulomb-type
rolling resistance that opposes each body's own rotation and that the integrator applies
(type A, :func:`constant_torque`; 0 for the other laws, whose torques are the six first
values).
"""
import math

from numba import njit


@njit(cache=True, error_model="numpy", inline="always")
def no_rolling(hroll, k, nx, ny, nz, wix, wiy, wiz, wjx, wjy, wjz, ai, aj, si, sj, r_eff,
               mu_r, eta_r, l_r, lever_kind, i_roll, fn_el, k_n, dt):
    """No rolling resistance."""
    return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0


@njit(cache=True, error_model="numpy", inline="always")
def constant_torque(hroll, k, nx, ny, nz, wix, wiy, wiz, wjx, wjy, wjz, ai, aj, si, sj, r_eff,
                    mu_r, eta_r, l_r, lever_kind, i_roll, fn_el, k_n, dt):
    """Type A, constant directional torque on each body (SPEC; the commercial package's form).

    tau_i = -mu_r F_n R_i w_i / |w_i|, R_i the distance from i's centre of mass (a clump's
    for a member sphere) to the contact point; likewise for j with its own angular velocity.
    Returned as the magnitudes mu_r F_n R_i and mu_r F_n R_j: the integrator applies the sum
    over a body's contacts against its rotation (kernels/integrate.py `_spin_kick`,
    kernels/bodies.py `_roll_resist`), so that within a half step it can at most stop the
    rotation, never reverse it.  The law is set-valued at w = 0, as Coulomb friction is at
    zero slip: applied explicitly with the direction w_i / |w_i| of the last force
    evaluation, the torque flips every step on a body at rest, which then rocks and, on a
    slope, creeps (a slope of seeds keeps trickling long after it should rest; with this
    form it comes to rest).  While a body turns faster than one half step's resistance can
    stop, the result is the explicit law's.
    """
    f = mu_r * fn_el
    return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, f * ai, f * aj


# The levers of type A's variants (``lever_kind`` of :func:`constant_torque_lever`); the
# simulation writes the contact model's into the interaction table (column LEVER_KIND), so
# that the three variants share one compiled kernel instead of compiling one each.
# LEVER_NONE: the law takes none.
LEVER_NONE, LEVER_SPHERE, LEVER_EFFECTIVE, LEVER_FIXED = 0.0, 1.0, 2.0, 3.0


@njit(cache=True, error_model="numpy", inline="always")
def constant_torque_lever(hroll, k, nx, ny, nz, wix, wiy, wiz, wjx, wjy, wjz, ai, aj, si, sj,
                          r_eff, mu_r, eta_r, l_r, lever_kind, i_roll, fn_el, k_n, dt):
    """Type A as :func:`constant_torque`, with another lever than the distance from the
    body's centre of mass, applied against each body's own rotation in the same way:

    * LEVER_SPHERE (``constant_torque_member``): mu_r F_n s_i, s_i the distance from the
      touching sphere's own centre to the contact point, whatever body it belongs to.  For a
      seed built of many small bonded spheres (Study A's DEM seed: 0.35 mm elements) each
      element is a particle of its own, so its lever is its radius; on a rigid clump of a few
      large spheres this keeps the lever at the member's scale instead of the seed's;
    * LEVER_EFFECTIVE (``constant_torque_effective``): the contact's effective radius R* =
      r_i r_j / (r_i + r_j) (r_i for a wall) as the lever of both bodies, the lever
      LIGGGHTS' rolling laws (cdt, epsd) use;
    * LEVER_FIXED (``constant_torque_fixed``): a lever of fixed length l_r (the
      interaction's ``rolling_lever``) on both bodies.  Stands in for a seed model the rigid
      clump replaces: Study A's DEM seed is 440 bonded spheres of 0.35 mm, each a particle
      whose type-A lever is its own radius, so at every element contact the torque is
      mu_r F_n x 0.35 mm whatever the seed's size; ``rolling_lever=0.35e-3`` gives a clump
      that torque.
    """
    f = mu_r * fn_el
    if lever_kind == LEVER_SPHERE:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, f * si, f * sj
    g = f * (r_eff if lever_kind == LEVER_EFFECTIVE else l_r)
    return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, g, g


@njit(cache=True, error_model="numpy", inline="always")
def cdt(hroll, k, nx, ny, nz, wix, wiy, wiz, wjx, wjy, wjz, ai, aj, si, sj, r_eff,
        mu_r, eta_r, l_r, lever_kind, i_roll, fn_el, k_n, dt):
    """Constant directional torque on the relative rotation (LIGGGHTS ``rolling_friction cdt``).

    tau_i = -mu_r F_n R* w_r / |w_r|, w_r = w_i - w_j, with the part along the normal
    removed afterwards (no torsional resistance), and tau_j = -tau_i: LIGGGHTS 3.8.0's
    rolling_model_cdt.h.  Used by the reference benchmark against LIGGGHTS.
    """
    wrx = wix - wjx
    wry = wiy - wjy
    wrz = wiz - wjz
    wr = math.sqrt(wrx * wrx + wry * wry + wrz * wrz)
    if wr > 0.0:
        s = -mu_r * fn_el * r_eff / wr
        tx, ty, tz = s * wrx, s * wry, s * wrz
        tn = tx * nx + ty * ny + tz * nz      # no torsion: drop the part along the normal
        tx -= tn * nx
        ty -= tn * ny
        tz -= tn * nz
        return tx, ty, tz, -tx, -ty, -tz, 0.0, 0.0
    return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0


@njit(cache=True, error_model="numpy", inline="always")
def epsd(hroll, k, nx, ny, nz, wix, wiy, wiz, wjx, wjy, wjz, ai, aj, si, sj, r_eff,
         mu_r, eta_r, l_r, lever_kind, i_roll, fn_el, k_n, dt):
    """Type C, elastic-plastic spring-dashpot (Ai, Chen, Rotter, Ooi 2011, Powder Technol.
    206:269-282, model C).

    Spring: M_k += -k_r dtheta_r on the rolling part of the relative rotation (the component
    in the tangent plane), k_r = 2.25 k_n mu_r^2 R*^2 (Iwashita & Oda's stiffness, as in
    Ai et al. and LIGGGHTS' epsd), capped at |M_k| <= mu_r R* F_n.  Dashpot while the
    spring is below the cap: M_d = -eta_r 2 sqrt(I_r k_r) w_r (their critical-damping form,
    I_r the equivalent rolling inertia); at the cap the dashpot is off (their f = 0).  A
    pile at rest comes to a standstill instead of rocking as under type A.
    """
    wrx = wix - wjx
    wry = wiy - wjy
    wrz = wiz - wjz
    wn = wrx * nx + wry * ny + wrz * nz      # twisting part: not resisted
    wrx -= wn * nx
    wry -= wn * ny
    wrz -= wn * nz
    kr = 2.25 * k_n * mu_r * mu_r * r_eff * r_eff
    mx = hroll[k, 0]
    my = hroll[k, 1]
    mz = hroll[k, 2]
    mn = mx * nx + my * ny + mz * nz          # keep the stored torque in the tangent plane
    mx -= mn * nx
    my -= mn * ny
    mz -= mn * nz
    mx -= kr * wrx * dt
    my -= kr * wry * dt
    mz -= kr * wrz * dt
    cap = mu_r * r_eff * fn_el
    m2 = mx * mx + my * my + mz * mz
    cr = 0.0
    if m2 > cap * cap:
        ratio = cap / math.sqrt(m2)
        mx *= ratio
        my *= ratio
        mz *= ratio
    else:
        cr = eta_r * 2.0 * math.sqrt(i_roll * kr)
    hroll[k, 0] = mx
    hroll[k, 1] = my
    hroll[k, 2] = mz
    tx = mx - cr * wrx
    ty = my - cr * wry
    tz = mz - cr * wrz
    return tx, ty, tz, -tx, -ty, -tz, 0.0, 0.0


ROLLING_LAWS = {"none": "no_rolling", "constant_torque": "constant_torque",
                "constant_torque_member": "constant_torque_lever",
                "constant_torque_effective": "constant_torque_lever",
                "constant_torque_fixed": "constant_torque_lever", "cdt": "cdt", "epsd": "epsd"}
# the lever each name asks of constant_torque_lever (the other laws take none)
ROLLING_LEVER_KINDS = {"none": LEVER_NONE, "constant_torque": LEVER_NONE,
                       "constant_torque_member": LEVER_SPHERE,
                       "constant_torque_effective": LEVER_EFFECTIVE,
                       "constant_torque_fixed": LEVER_FIXED, "cdt": LEVER_NONE, "epsd": LEVER_NONE}
ROLLING_NEEDS_HISTORY = {"none": False, "constant_torque": False,
                         "constant_torque_member": False, "constant_torque_effective": False,
                         "constant_torque_fixed": False, "cdt": False, "epsd": True}
