"""Parallel bonds between spheres (njit): incremental forces and moments, breakage.

The law of docs/sources.md (the commercial package's bonding model, after Potyondy &
Cundall 2004, Int. J. Rock Mech. Min. Sci. 41, 1329): from the moment a bond forms, per step

    dF_n = S_n A v_n dt,  dF_t = S_t A v_t dt,  dM_n = S_t J w_n dt,  dM_t = S_n (J/2) w_t dt

with v, w the velocity and angular velocity of j relative to i at the bond (n from i to j),
A = pi R_B^2, J = pi R_B^4 / 2, S_n, S_t stiffnesses per unit area (N/m^3).  The force and
moment stored are those on i; j gets the opposite.  The bond point lies on the line of
centres, splitting it in the ratio of the radii.

Objectivity: the stored shear force and bending moment live in the plane normal to the
bond.  Each step they are turned with the bond: projected on the new plane and rescaled to
their length (the tilt of n), then turned about n by the mean spin of the two spheres about
n, s = (w_i + w_j).n dt / 2, with Cayley's form of the rotation, p' = ((1 - s^2/4) p +
s n x p) / (1 + s^2/4), which keeps the length exactly (Potyondy & Cundall's "rotation of
the contact plane").  A pair turning as one rigid body therefore carries its loads along
instead of building spurious ones.  What remains for a pair that turns while loaded is the
incremental law's energy error of second order in the step (2e-4 of the energy over a full
turn at 2 % of the critical step, four times less at half the step: tests/dem/test_bonds.py);
a pair oscillating along its axis keeps its energy to 1e-8.

Breakage: a bond breaks when the tensile stress F_n/A + 2 |M_t| R_B / J (F_n > 0 in
tension) exceeds sigma_c, or the shear stress |F_t|/A + |M_n| R_B / J exceeds tau_c
(checked after the increment, compared in squares so that no square root is taken unless a
bond breaks; a broken bond carries nothing from that step on; it is flagged as broken in
tension or in shear by the larger of sigma/sigma_c and tau/tau_c).  Bond loads are added
on top of the Hertz-Mindlin contact of the two spheres (which acts only while they
overlap), as a parallel bond acts beside the contact.

Optional viscous damping (default off): a dashpot beside each of the four springs,
F = -c v_rel (normal and shear at the bond point), M = -c w_rel (twist and bending), with
c = 2 zeta sqrt(k mu) of the two-body system (mu the pair's effective mass or moment of
inertia for that motion), computed when the bond is formed (dem.Simulation.add_bond).
Damping loads are not stored and do not enter the breakage stresses.

Arrays: bi, bj (nb,) int64 sphere indices; bpar (nb, 11): [0] S_n, [1] S_t (N/m^3),
[2] sigma_c, [3] tau_c (Pa), [4] R_B (m), [5] c_n, [6] c_t (N s/m), [7] c_twist,
[8] c_bend (N m s), [9] 1/A (1/m^2), [10] R_B/J (1/m^3); bstate (nb, 8): [0] F_n
scalar (N, + tension), [1:4] F_t (N), [4] M_n scalar (N m), [5:8] M_t (N m); bflag (nb,)
int64: 0 intact, 1 broken in tension, 2 broken in shear; btime (nb,) time of breakage (s;
inf while intact).
"""
import math

from numba import njit

INTACT = 0
BROKEN_TENSION = 1
BROKEN_SHEAR = 2
# the columns of a bond's parameter row (bpar)
BOND_SN, BOND_ST, BOND_SIGMA_C, BOND_TAU_C, BOND_RADIUS = 0, 1, 2, 3, 4
BOND_DASHPOTS = 5      # 5:9 c_n, c_t, c_twist, c_bend (Simulation's input row: zeta in 5)
BOND_INV_AREA, BOND_R_OVER_J = 9, 10
N_BOND_PARAMS = 11
# the columns of a bond's state row (bstate): F_t and M_t take three each
BOND_FN, BOND_FT, BOND_MN, BOND_MT = 0, 1, 4, 5
N_BOND_STATE = 8


@njit(cache=True, error_model="numpy", inline="always")
def _turn(px, py, pz, nx, ny, nz, c1, c2):
    """p put into the plane normal to n with its length kept, then turned about n by the
    angle whose Cayley coefficients are c1 = (1 - s^2/4)/(1 + s^2/4), c2 = s/(1 + s^2/4)."""
    len2 = px * px + py * py + pz * pz
    pn = px * nx + py * ny + pz * nz
    rest = len2 - pn * pn
    if rest <= 0.0:
        return 0.0, 0.0, 0.0
    k = math.sqrt(len2 / rest)
    px = (px - pn * nx) * k
    py = (py - pn * ny) * k
    pz = (pz - pn * nz) * k
    return (c1 * px + c2 * (ny * pz - nz * py), c1 * py + c2 * (nz * px - nx * pz),
            c1 * pz + c2 * (nx * py - ny * px))


@njit(cache=True, error_model="numpy")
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
        inv = 1.0 / d
        nx, ny, nz = dx * inv, dy * inv, dz * inv
        ri = rad[i]
        rj = rad[j]
        # the bond's centre: on the line of centres, splitting it in the radii's ratio
        ai = d * ri / (ri + rj)
        aj = d - ai
        oix, oiy, oiz = omg[i, 0], omg[i, 1], omg[i, 2]
        ojx, ojy, ojz = omg[j, 0], omg[j, 1], omg[j, 2]
        # velocity of j's material point at the bond relative to i's
        vx = (vel[j, 0] - aj * (ojy * nz - ojz * ny)
              - vel[i, 0] - ai * (oiy * nz - oiz * ny))
        vy = (vel[j, 1] - aj * (ojz * nx - ojx * nz)
              - vel[i, 1] - ai * (oiz * nx - oix * nz))
        vz = (vel[j, 2] - aj * (ojx * ny - ojy * nx)
              - vel[i, 2] - ai * (oix * ny - oiy * nx))
        vn = vx * nx + vy * ny + vz * nz
        vtx, vty, vtz = vx - vn * nx, vy - vn * ny, vz - vn * nz
        wx = ojx - oix
        wy = ojy - oiy
        wz = ojz - oiz
        wn = wx * nx + wy * ny + wz * nz
        wtx, wty, wtz = wx - wn * nx, wy - wn * ny, wz - wn * nz
        sn = bpar[b, BOND_SN]
        st = bpar[b, BOND_ST]
        rb = bpar[b, BOND_RADIUS]
        area = math.pi * rb * rb
        polar = 0.5 * area * rb * rb
        # turn the stored shear force and bending moment with the bond: onto the plane
        # normal to n with their length kept (the tilt of n), then about n by the mean spin
        # (Cayley's form of the rotation: length kept exactly; see the module docstring)
        spin = 0.5 * ((oix + ojx) * nx + (oiy + ojy) * ny + (oiz + ojz) * nz) * dt
        h = 0.25 * spin * spin
        cay = 1.0 / (1.0 + h)
        c1 = (1.0 - h) * cay
        c2 = spin * cay
        f, m = BOND_FT, BOND_MT
        ftx, fty, ftz = _turn(bstate[b, f], bstate[b, f + 1], bstate[b, f + 2], nx, ny, nz, c1, c2)
        mtx, mty, mtz = _turn(bstate[b, m], bstate[b, m + 1], bstate[b, m + 2], nx, ny, nz, c1, c2)
        ka = sn * area * dt
        kt = st * area * dt
        fn = bstate[b, BOND_FN] + ka * vn
        ftx += kt * vtx
        fty += kt * vty
        ftz += kt * vtz
        mn = bstate[b, BOND_MN] + st * polar * wn * dt
        kb = 0.5 * sn * polar * dt
        mtx += kb * wtx
        mty += kb * wty
        mtz += kb * wtz
        # breakage: sigma = F_n/A + 2 |M_t| R_B/J > sigma_c or tau = |F_t|/A + |M_n| R_B/J
        # > tau_c, compared in squares (no square root unless a bond breaks)
        inv_a = bpar[b, BOND_INV_AREA]
        c_rj = bpar[b, BOND_R_OVER_J]
        s_rest = bpar[b, BOND_SIGMA_C] - fn * inv_a
        t_rest = bpar[b, BOND_TAU_C] - abs(mn) * c_rj
        mt2 = mtx * mtx + mty * mty + mtz * mtz
        ft2 = ftx * ftx + fty * fty + ftz * ftz
        if (s_rest < 0.0 or 4.0 * c_rj * c_rj * mt2 > s_rest * s_rest
                or t_rest < 0.0 or inv_a * inv_a * ft2 > t_rest * t_rest):
            sigma = fn * inv_a + 2.0 * c_rj * math.sqrt(mt2)
            tau = math.sqrt(ft2) * inv_a + abs(mn) * c_rj
            tensile = sigma / bpar[b, BOND_SIGMA_C] >= tau / bpar[b, BOND_TAU_C]
            bflag[b] = BROKEN_TENSION if tensile else BROKEN_SHEAR
            btime[b] = t
            for o in range(N_BOND_STATE):
                bstate[b, o] = 0.0
            nbroken += 1
            continue
        bstate[b, BOND_FN] = fn
        bstate[b, BOND_FT] = ftx
        bstate[b, BOND_FT + 1] = fty
        bstate[b, BOND_FT + 2] = ftz
        bstate[b, BOND_MN] = mn
        bstate[b, BOND_MT] = mtx
        bstate[b, BOND_MT + 1] = mty
        bstate[b, BOND_MT + 2] = mtz
        # loads on i (j gets the opposite force and moment); dashpots added, not stored
        fx = fn * nx + ftx
        fy = fn * ny + fty
        fz = fn * nz + ftz
        mx = mn * nx + mtx
        my = mn * ny + mty
        mz = mn * nz + mtz
        cn = bpar[b, BOND_DASHPOTS]
        if cn > 0.0:
            ct = bpar[b, BOND_DASHPOTS + 1]
            cw = bpar[b, BOND_DASHPOTS + 2]
            cb = bpar[b, BOND_DASHPOTS + 3]
            fx += cn * vn * nx + ct * vtx
            fy += cn * vn * ny + ct * vty
            fz += cn * vn * nz + ct * vtz
            mx += cw * wn * nx + cb * wtx
            my += cw * wn * ny + cb * wty
            mz += cw * wn * nz + cb * wtz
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
