"""Normal-force slot: njit sub-laws, arrays in, numbers out.

Every normal law has the signature

    law(delta, vn, r_eff, m_eff, e_eff, damp) -> (fn_total, fn_elastic, k_tangent)

delta  overlap (m, > 0); vn relative normal velocity of i with respect to j along the
normal that points from j to i (m/s, negative while approaching); r_eff, m_eff the
effective radius (m) and mass (kg); e_eff the effective Young's modulus E* (Pa); damp the
pair's normal damping factor -2 sqrt(5/6) beta sqrt(2 E*) (beta = ln(e) / sqrt(ln(e)^2 +
pi^2) <= 0, from the restitution coefficient), precomputed per pair of materials.  Returned forces are the scalar normal force on i along the normal (N, positive
repulsive) and its elastic part; k_tangent is the tangent stiffness dF/d(delta) (N/m), which
other slots (rolling, later bonds) read.

Source of the formulas: docs/sources.md, "DEM contact laws as the commercial package
defines them" (the same constants appear in LIGGGHTS' normal_model_hertz.h).
"""
import math

from numba import njit


@njit(cache=True, error_model="numpy", inline="always")
def hertz(delta, vn, r_eff, m_eff, e_eff, damp):
    """Hertz normal force with restitution-based viscous damping.

    F_n = 4/3 E* sqrt(R*) delta^(3/2); S_n = 2 E* sqrt(R* delta);
    F_n^d = -2 sqrt(5/6) beta sqrt(S_n m*) v_n, computed as damp * (R* delta)^(1/4)
    sqrt(m*) v_n with damp = -2 sqrt(5/6) beta sqrt(2 E*) from the pair table (the same
    factor (R* delta)^(1/4) sqrt(m*) serves the tangential damping: one square root less).
    The total force is not clipped at zero (as in the commercial package and in LIGGGHTS'
    default), so the damping can briefly pull at the very end of a contact.
    """
    sqrt_rd = math.sqrt(r_eff * delta)
    k_tangent = 2.0 * e_eff * sqrt_rd
    fn_el = (2.0 / 3.0) * k_tangent * delta
    gamma = damp * math.sqrt(sqrt_rd * m_eff)
    return fn_el - gamma * vn, fn_el, k_tangent


NORMAL_LAWS = {"hertz": "hertz"}
