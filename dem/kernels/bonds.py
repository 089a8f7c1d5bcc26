"""Parallel bonds between spheres (njit): incremental forces and moments, breakage.

The law of ../shared/SPEC.md (the commercial package's bonding model, after Potyondy &
Cundall 2004, Int. J. Rock Mech. Min. Sci. 41, 1329): from the moment a bond forms, per step

    dF_n = S_n A v_n dt,  dF_t = S_t A v_t dt,  dM_n = S_t J w_n dt,  dM_t = S_n (J/2) w_t dt

with v, w the velocity and angular velocity of j relative to i at the bond (n from i to j),
A = pi R_B^2, J = pi R_B^4 / 2, S_n, S_t stiffnesses per unit area (N/m^3).  The force and
moment stored are those on i; j gets the opposite.  The shear force and bending moment are
kept in the plane normal to the bond: projected on it each step with their length kept.
A bond breaks when the tensile stress F_n/A + 2 |M_t| R_B / J (F_n > 0 in tension) exceeds
sigma_c, or the shear stress |F_t|/A + |M_n| R_B / J exceeds tau_c.  Bond loads are added
on top of the Hertz-Mindlin contact of the two spheres (which acts only while they overlap),
as a parallel bond acts beside the contact.

Arrays: bi, bj (nb,) int64 sphere indices; bpar (nb, 5): S_n, S_t (N/m^3), sigma_c, tau_c
(Pa), R_B (m); bstate (nb, 8): [0] F_n scalar (N, + tension), [1:4] F_t (N), [4] M_n
scalar (N m), [5:8] M_t (N m); bflag (nb,) int64: 0 intact, 1 broken in tension, 2 broken
in shear; btime (nb,) time of breakage (s; inf while intact).
"""
import math

from numba import njit

INTACT = 0
BROKEN_TENSION = 1
BROKEN_SHEAR = 2


@njit(cache=True, error_model="numpy", fastmath=True)
def bond_forces(pos, vel, omg, rad, bi, bj, bpar, bstate, bflag, btime, dt, t, fb):
    """Advance the intact bonds by dt, break the overloaded ones, and add their loads to
    fb (N, 6): force in columns 0-2, torque in 3-5.  Returns the number broken now."""
    nbroken = 0
    for b in range(bi.shape[0]):
        if bflag[b] != INTACT:
            continue
        i = bi[b]
        j = bj[b]
        dx = pos[j, 0] - pos[i, 0]
        dy = pos[j, 1] - pos[i, 1]
        dz = pos[j, 2] - pos[i, 2]
        d = math.sqrt(dx * dx + dy * dy + dz * dz)
        nx, ny, nz = dx / d, dy / d, dz / d
        ri = rad[i]
        rj = rad[j]
        # the bond's centre: on the line of centres, splitting the gap in the radii' ratio
        ai = d * ri / (ri + rj)
        aj = d - ai
        # velocity of j's material point at the bond relative to i's
        vx = (vel[j, 0] - aj * (omg[j, 1] * nz - omg[j, 2] * ny)
              - vel[i, 0] - ai * (omg[i, 1] * nz - omg[i, 2] * ny))
        vy = (vel[j, 1] - aj * (omg[j, 2] * nx - omg[j, 0] * nz)
              - vel[i, 1] - ai * (omg[i, 2] * nx - omg[i, 0] * nz))
        vz = (vel[j, 2] - aj * (omg[j, 0] * ny - omg[j, 1] * nx)
              - vel[i, 2] - ai * (omg[i, 0] * ny - omg[i, 1] * nx))
        vn = vx * nx + vy * ny + vz * nz
        vtx, vty, vtz = vx - vn * nx, vy - vn * ny, vz - vn * nz
        wx = omg[j, 0] - omg[i, 0]
        wy = omg[j, 1] - omg[i, 1]
        wz = omg[j, 2] - omg[i, 2]
        wn = wx * nx + wy * ny + wz * nz
        wtx, wty, wtz = wx - wn * nx, wy - wn * ny, wz - wn * nz
        sn = bpar[b, 0]
        st = bpar[b, 1]
        rb = bpar[b, 4]
        area = math.pi * rb * rb
        polar = 0.5 * math.pi * rb ** 4
        st_ = bstate[b]
        # keep the stored shear force and bending moment in the plane normal to the bond
        for o in (1, 5):
            px, py, pz = st_[o], st_[o + 1], st_[o + 2]
            len0 = math.sqrt(px * px + py * py + pz * pz)
            if len0 > 0.0:
                pn = px * nx + py * ny + pz * nz
                px, py, pz = px - pn * nx, py - pn * ny, pz - pn * nz
                len1 = math.sqrt(px * px + py * py + pz * pz)
                k = len0 / len1 if len1 > 0.0 else 0.0
                st_[o], st_[o + 1], st_[o + 2] = px * k, py * k, pz * k
        st_[0] += sn * area * vn * dt
        st_[1] += st * area * vtx * dt
        st_[2] += st * area * vty * dt
        st_[3] += st * area * vtz * dt
        st_[4] += st * polar * wn * dt
        st_[5] += sn * 0.5 * polar * wtx * dt
        st_[6] += sn * 0.5 * polar * wty * dt
        st_[7] += sn * 0.5 * polar * wtz * dt
        fn = st_[0]
        ft = math.sqrt(st_[1] ** 2 + st_[2] ** 2 + st_[3] ** 2)
        mn = abs(st_[4])
        mt = math.sqrt(st_[5] ** 2 + st_[6] ** 2 + st_[7] ** 2)
        sigma = fn / area + 2.0 * mt * rb / polar
        tau = ft / area + mn * rb / polar
        if sigma > bpar[b, 2] or tau > bpar[b, 3]:
            bflag[b] = BROKEN_TENSION if sigma / bpar[b, 2] >= tau / bpar[b, 3] else BROKEN_SHEAR
            btime[b] = t
            for o in range(8):
                st_[o] = 0.0
            nbroken += 1
            continue
        # loads on i (j gets the opposite force and moment)
        fx = fn * nx + st_[1]
        fy = fn * ny + st_[2]
        fz = fn * nz + st_[3]
        mx = st_[4] * nx + st_[5]
        my = st_[4] * ny + st_[6]
        mz = st_[4] * nz + st_[7]
        fb[i, 0] += fx
        fb[i, 1] += fy
        fb[i, 2] += fz
        fb[j, 0] -= fx
        fb[j, 1] -= fy
        fb[j, 2] -= fz
        # torque of the force about each centre: i's arm is +ai n, j's is -aj n
        cx = ny * fz - nz * fy
        cy = nz * fx - nx * fz
        cz = nx * fy - ny * fx
        fb[i, 3] += mx + ai * cx
        fb[i, 4] += my + ai * cy
        fb[i, 5] += mz + ai * cz
        fb[j, 3] += -mx + aj * cx
        fb[j, 4] += -my + aj * cy
        fb[j, 5] += -mz + aj * cz
    return nbroken
