"""Rigid clumps (multi-sphere bodies): member loads summed into the body, the body moved,
the members moved with it (njit).

Body state, structure of arrays (nb bodies): bpos (nb, 3) centre of mass m, bvel (nb, 3)
m/s, bang (nb, 3) angular momentum in the world frame kg m^2/s, bquat (nb, 4) orientation
(w, x, y, z), body frame -> world, body frame = principal axes, bmass (nb,) kg, binert
(nb, 3) principal moments kg m^2, brange (nb, 2) member sphere range [first, end) of each
body (a body's members are contiguous; free spheres may lie between bodies), rel (N, 3)
member centres in the body frame (m; zero for free spheres), roff (N, 3) the same in the
world frame, R r, kept up to date with the members (the lever of rolling friction, measured
from the body's centre of mass; zero for free spheres).

During a run (contact_loops.advance) the body state is kept in rows, one contiguous array a
component (:func:`body_soa`), so that the integration is one loop over bodies that LLVM
turns into 4-wide vector code; the member loads are summed and the members placed by the
threads' particle chunks (:func:`body_chunks`).

Integrator: velocity Verlet for the centre of mass, and for the rotation the angular
momentum kicked by the torque with the free rotation in between split into exact rotations
about the principal axes, 3-2-1-2-3 with half, half, full, half, half steps (the symmetric
splitting of Dullweber, Leimkuhler & McLachlan 1997, "NO_SQUISH" of Miller et al. 2002).
Each sub-rotation conserves the world angular momentum exactly and the composition is
symplectic and time-reversible, so a torque-free body keeps its angular momentum to
rounding and its kinetic energy within a bounded O(dt^2) oscillation over long runs.
"""
import math

import numpy as np
from numba import njit, prange

from dem.kernels.integrate import skin_used2


@njit(inline="always")
def quat_to_matrix(q0, q1, q2, q3):
    """Rotation matrix (row-major 9-tuple) of the unit quaternion (w, x, y, z)."""
    return (1.0 - 2.0 * (q2 * q2 + q3 * q3), 2.0 * (q1 * q2 - q0 * q3), 2.0 * (q1 * q3 + q0 * q2),
            2.0 * (q1 * q2 + q0 * q3), 1.0 - 2.0 * (q1 * q1 + q3 * q3), 2.0 * (q2 * q3 - q0 * q1),
            2.0 * (q1 * q3 - q0 * q2), 2.0 * (q2 * q3 + q0 * q1), 1.0 - 2.0 * (q1 * q1 + q2 * q2))


@njit(inline="always")
def _omega(R, L0, L1, L2, j0, j1, j2):
    """World angular velocity R diag(j) R^T L, j = 1 / I the inverse principal moments."""
    return _to_world(R, (R[0] * L0 + R[3] * L1 + R[6] * L2) * j0,
                     (R[1] * L0 + R[4] * L1 + R[7] * L2) * j1,
                     (R[2] * L0 + R[5] * L1 + R[8] * L2) * j2)


@njit(inline="always")
def _to_world(R, b0, b1, b2):
    """R b: a body-frame vector in the world frame."""
    return (R[0] * b0 + R[1] * b1 + R[2] * b2,
            R[3] * b0 + R[4] * b1 + R[5] * b2,
            R[6] * b0 + R[7] * b1 + R[8] * b2)


@njit(inline="always")
def _cos_sin(x):
    """(cos x, sin x).  Per step a body turns by a small angle (|x| ~ 1e-3 rad), where a
    short Taylor series is exact to rounding: to x^5 / x^6 for |x| <= 0.005 and to x^9 /
    x^10 for |x| <= 0.1 (the first term left out is below 4e-18 relative).  With five axis
    rotations per body and step, libm's cos and sin are a large part of the rotation's cost,
    and the series has no calls."""
    ax = abs(x)
    x2 = x * x
    if ax <= 0.005:
        return (1.0 - 0.5 * x2 * (1.0 - x2 * (1.0 / 12.0) * (1.0 - x2 * (1.0 / 30.0))),
                x * (1.0 - x2 * (1.0 / 6.0) * (1.0 - x2 * (1.0 / 20.0))))
    if ax <= 0.1:
        s = x * (1.0 + x2 * (-1.0 / 6.0 + x2 * (1.0 / 120.0 + x2 * (-1.0 / 5040.0
                                                                     + x2 * (1.0 / 362880.0)))))
        c = 1.0 + x2 * (-0.5 + x2 * (1.0 / 24.0 + x2 * (-1.0 / 720.0 + x2 * (
            1.0 / 40320.0 - x2 * (1.0 / 3628800.0)))))
        return c, s
    return math.cos(x), math.sin(x)


@njit(inline="always")
def _axis_rotation(ax, tau, w, x, y, z, l0, l1, l2, inv_i):
    """Free rotation about body axis `ax` for time tau: the body turns by phi = tau L_ax / I
    (inv_i = 1 / I) about that axis (q <- q (cos phi/2, sin phi/2 e_ax)); the body-frame
    momentum (l0, l1, l2) turns by -phi.  Returns the new (w, x, y, z, l0, l1, l2)."""
    la = l0 if ax == 0 else (l1 if ax == 1 else l2)
    half = 0.5 * tau * la * inv_i
    ch, sh = _cos_sin(half)
    c = 1.0 - 2.0 * sh * sh          # cos(phi), sin(phi) from the half angle
    s = 2.0 * sh * ch
    if ax == 0:
        return (w * ch - x * sh, x * ch + w * sh, y * ch + z * sh, z * ch - y * sh,
                l0, c * l1 + s * l2, -s * l1 + c * l2)
    if ax == 1:
        return (w * ch - y * sh, x * ch - z * sh, y * ch + w * sh, z * ch + x * sh,
                -s * l2 + c * l0, l1, c * l2 + s * l0)
    return (w * ch - z * sh, x * ch + y * sh, y * ch - x * sh, z * ch + w * sh,
            c * l0 + s * l1, -s * l0 + c * l1, l2)


@njit(inline="always")
def _free_rotation(dt, w, x, y, z, R, L0, L1, L2, j0, j1, j2):
    """Free rotation over dt by the symmetric 3-2-1-2-3 splitting, from orientation (w, x,
    y, z) with matrix R and world angular momentum L (j0..j2: inverse principal moments).
    Returns the new unit quaternion and the body-frame angular momentum in the new frame."""
    l0 = R[0] * L0 + R[3] * L1 + R[6] * L2
    l1 = R[1] * L0 + R[4] * L1 + R[7] * L2
    l2 = R[2] * L0 + R[5] * L1 + R[8] * L2
    h = 0.5 * dt
    w, x, y, z, l0, l1, l2 = _axis_rotation(2, h, w, x, y, z, l0, l1, l2, j2)
    w, x, y, z, l0, l1, l2 = _axis_rotation(1, h, w, x, y, z, l0, l1, l2, j1)
    w, x, y, z, l0, l1, l2 = _axis_rotation(0, dt, w, x, y, z, l0, l1, l2, j0)
    w, x, y, z, l0, l1, l2 = _axis_rotation(1, h, w, x, y, z, l0, l1, l2, j1)
    w, x, y, z, l0, l1, l2 = _axis_rotation(2, h, w, x, y, z, l0, l1, l2, j2)
    nq = 1.0 / math.sqrt(w * w + x * x + y * y + z * z)
    return w * nq, x * nq, y * nq, z * nq, l0, l1, l2


# Rows of the structure-of-arrays body state that advance keeps during a call (the
# integration is a loop over bodies that the compiler turns into 4-wide vector code only when
# every quantity is a contiguous row); nv = the bodies padded (body_soa)
SX, SV, SL, SQ = 0, 3, 6, 9           # state S (13, nv): position, velocity, momentum, quaternion
KJ, KM = 0, 3                         # constants K (4, nv): inverse principal moments, mass
LF, LT, LR = 0, 3, 6                  # loads D (7, nv): force, torque, rolling resistance
MR_, MW = 0, 9                        # motion M (12, nv): orientation matrix, angular velocity


VBLOCK = 32     # bodies of one block of the vector loop; the rows are padded to whole blocks


@njit(cache=True, error_model="numpy")
def body_soa(bpos, bvel, bang, bquat, bmass, binert, bforce, btorque, broll, nthreads):
    """The body state as rows (structure of arrays): S (13, nv), K (4, nv), D (7, nv), and
    scratch M (12, nv) and flag (nv,) for :func:`body_update`; nv: the nb bodies padded
    with bodies at rest (unit mass and moments, no load) to whole blocks of VBLOCK for each
    of nthreads threads."""
    nb = bpos.shape[0]
    per = VBLOCK * nthreads
    nv = (nb + per - 1) // per * per
    S = np.zeros((13, nv))
    K = np.ones((4, nv))
    D = np.zeros((7, nv))
    S[SQ, nb:] = 1.0
    for b in range(nb):
        for d in range(3):
            S[SX + d, b] = bpos[b, d]
            S[SV + d, b] = bvel[b, d]
            S[SL + d, b] = bang[b, d]
            K[KJ + d, b] = 1.0 / binert[b, d]
            D[LF + d, b] = bforce[b, d]
            D[LT + d, b] = btorque[b, d]
        for d in range(4):
            S[SQ + d, b] = bquat[b, d]
        K[KM, b] = bmass[b]
        D[LR, b] = broll[b]
    return S, K, D, np.zeros((12, nv)), np.zeros(nv)


@njit(cache=True, error_model="numpy")
def body_aos(S, D, bpos, bvel, bang, bquat, bforce, btorque, broll):
    """Back from :func:`body_soa`'s rows to the (nb, k) arrays of the simulation."""
    for b in range(bpos.shape[0]):
        for d in range(3):
            bpos[b, d] = S[SX + d, b]
            bvel[b, d] = S[SV + d, b]
            bang[b, d] = S[SL + d, b]
            bforce[b, d] = D[LF + d, b]
            btorque[b, d] = D[LT + d, b]
        for d in range(4):
            bquat[b, d] = S[SQ + d, b]
        broll[b] = D[LR, b]


@njit(inline="always")
def _fmax(a, b):
    """max(a, b) as a select (the builtin max is a call, which keeps a loop scalar)."""
    return a if a > b else b


@njit(inline="always")
def _cos_sin_poly(x):
    """(cos x, sin x) by the Taylor series to x^10 / x^9, exact to rounding for |x| <= 0.1
    (the first term left out is below 4e-18 relative): no branch, so that the loop over
    bodies is vector code.  Larger angles are flagged and redone by :func:`_integrate_exact`
    (with :func:`_cos_sin`)."""
    x2 = x * x
    s = x * (1.0 + x2 * (-1.0 / 6.0 + x2 * (1.0 / 120.0 + x2 * (-1.0 / 5040.0
                                                                 + x2 * (1.0 / 362880.0)))))
    c = 1.0 + x2 * (-0.5 + x2 * (1.0 / 24.0 + x2 * (-1.0 / 720.0 + x2 * (
        1.0 / 40320.0 - x2 * (1.0 / 3628800.0)))))
    return c, s


@njit(inline="always")
def _axis_rotation_v(ax, tau, w, x, y, z, l0, l1, l2, inv_i):
    """:func:`_axis_rotation` without branches on data; also returns |half angle|."""
    la = l0 if ax == 0 else (l1 if ax == 1 else l2)
    half = 0.5 * tau * la * inv_i
    ch, sh = _cos_sin_poly(half)
    c = 1.0 - 2.0 * sh * sh
    s = 2.0 * sh * ch
    a = half if half > 0.0 else -half
    if ax == 0:
        return (w * ch - x * sh, x * ch + w * sh, y * ch + z * sh, z * ch - y * sh,
                l0, c * l1 + s * l2, -s * l1 + c * l2, a)
    if ax == 1:
        return (w * ch - y * sh, x * ch - z * sh, y * ch + w * sh, z * ch + x * sh,
                -s * l2 + c * l0, l1, c * l2 + s * l0, a)
    return (w * ch - z * sh, x * ch + y * sh, y * ch - x * sh, z * ch + w * sh,
            c * l0 + s * l1, -s * l0 + c * l1, l2, a)


@njit(inline="always")
def _roll_resist_v(L0, L1, L2, mroll, h, R, j0, j1, j2):
    """Angular momentum (world frame) after the type-A rolling resistance of magnitude mroll
    (N m, the sum over the body's contacts) over a half step h: a torque -mroll u along the
    body's rotation u = w / |w|, cut so that it can at most stop the rotation about u
    (w_new . u >= 0), never reverse it: the Coulomb-type law applied implicitly (see
    dem/contact/rolling.py, constant_torque).  R: the orientation, j0..j2 the inverse
    principal moments.  Worked in the body frame, where I^-1 is diagonal: w_b = l / I,
    u_b = w_b / |w|, and dw . u per unit angular impulse along u is u_b^T I^-1 u_b.
    Selects, not branches (vector loop): mroll = 0 or a body at rest leave L as it is."""
    l0 = R[0] * L0 + R[3] * L1 + R[6] * L2
    l1 = R[1] * L0 + R[4] * L1 + R[7] * L2
    l2 = R[2] * L0 + R[5] * L1 + R[8] * L2
    b0, b1, b2 = l0 * j0, l1 * j1, l2 * j2
    w2 = b0 * b0 + b1 * b1 + b2 * b2
    w = math.sqrt(w2)
    iw = 1.0 / _fmax(w, 1e-300)
    u0, u1, u2 = b0 * iw, b1 * iw, b2 * iw
    q = u0 * u0 * j0 + u1 * u1 * j1 + u2 * u2 * j2
    dl = h * mroll
    dl = w / _fmax(q, 1e-300) if dl * q > w else dl
    dl = dl if w2 > 0.0 else 0.0
    return (L0 - dl * (R[0] * u0 + R[1] * u1 + R[2] * u2),
            L1 - dl * (R[3] * u0 + R[4] * u1 + R[5] * u2),
            L2 - dl * (R[6] * u0 + R[7] * u1 + R[8] * u2))


@njit(cache=True, error_model="numpy", parallel=True)
def _sum_loads(bchunks, gravity, brange, S, K, D, pos, force, torque, rollm):
    """Member loads (force, torque about the centre of mass, rolling resistance) summed into
    each body, with its weight."""
    for c in prange(bchunks.shape[0] - 1):
        for b in range(bchunks[c], bchunks[c + 1]):
            m = K[KM, b]
            fx = m * gravity[0]
            fy = m * gravity[1]
            fz = m * gravity[2]
            tx = 0.0
            ty = 0.0
            tz = 0.0
            mr = 0.0
            X, Y, Z = S[SX, b], S[SX + 1, b], S[SX + 2, b]
            for i in range(brange[b, 0], brange[b, 1]):
                mr += rollm[i]
                gx, gy, gz = force[i, 0], force[i, 1], force[i, 2]
                rx, ry, rz = pos[i, 0] - X, pos[i, 1] - Y, pos[i, 2] - Z
                fx += gx
                fy += gy
                fz += gz
                tx += torque[i, 0] + ry * gz - rz * gy
                ty += torque[i, 1] + rz * gx - rx * gz
                tz += torque[i, 2] + rx * gy - ry * gx
            D[LF, b] = fx
            D[LF + 1, b] = fy
            D[LF + 2, b] = fz
            D[LT, b] = tx
            D[LT + 1, b] = ty
            D[LT + 2, b] = tz
            D[LR, b] = mr


@njit(inline="always")
def _store_motion(M, b, R, wx, wy, wz):
    M[MR_, b] = R[0]
    M[MR_ + 1, b] = R[1]
    M[MR_ + 2, b] = R[2]
    M[MR_ + 3, b] = R[3]
    M[MR_ + 4, b] = R[4]
    M[MR_ + 5, b] = R[5]
    M[MR_ + 6, b] = R[6]
    M[MR_ + 7, b] = R[7]
    M[MR_ + 8, b] = R[8]
    M[MW, b] = wx
    M[MW + 1, b] = wy
    M[MW + 2, b] = wz


@njit(cache=True, error_model="numpy", parallel=True)
def _integrate(nkick, moved, dt, px, py, pz, vx_, vy_, vz_, lx, ly, lz, qw_, qx_, qy_, qz_,
               K, D, r0, r1, r2, r3, r4, r5, r6, r7, r8, wx_, wy_, wz_, flag):
    """Kicks (nkick = 1 or 2 half kicks with the loads D), then, if moved, the free rotation
    and the drift; r0..r8 and wx_..wz_ get each body's orientation matrix (row-major) and
    angular velocity.  The state it changes comes as one array a component (the rows of S,
    see :func:`body_update`): LLVM turns this loop into 4-wide vector code only when it can
    tell that no two written rows overlap, which it cannot for rows of one 2-D array, and
    Numba marks the separate array arguments of a parallel loop as not aliased.  No branches
    on data for the same reason (a branch keeps LLVM from vectorising the loop).  A body that
    turns by more than 0.2 rad in a sub-rotation keeps its orientation and position here and
    gets flag 1: :func:`_integrate_exact` moves it (tests/dem/test_clumps.py checks both
    paths)."""
    h = 0.5 * dt
    k2 = 1.0 if nkick == 2 else 0.0
    tau = dt if moved else 0.0
    hh = 0.5 * tau
    # the rows hold whole blocks of VBLOCK bodies per thread (body_soa pads them), and the
    # parallel loop gives each thread an equal share: every body goes through the vector
    # code, none through the scalar remainder loop, which rounds otherwise (a body's motion
    # must not depend on how many bodies come before it).  A loop over blocks with an inner
    # loop over their bodies stays scalar.
    for b in prange(px.shape[0]):
        j0, j1, j2 = K[KJ, b], K[KJ + 1, b], K[KJ + 2, b]
        im = h / K[KM, b]
        fx, fy, fz = D[LF, b], D[LF + 1, b], D[LF + 2, b]
        tx, ty, tz = D[LT, b], D[LT + 1, b], D[LT + 2, b]
        mr = D[LR, b]
        qw, qx, qy, qz = qw_[b], qx_[b], qy_[b], qz_[b]
        R = quat_to_matrix(qw, qx, qy, qz)      # the orientation the loads were evaluated at
        vx = vx_[b] + fx * im * (1.0 + k2)
        vy = vy_[b] + fy * im * (1.0 + k2)
        vz = vz_[b] + fz * im * (1.0 + k2)
        L0 = lx[b] + tx * h
        L1 = ly[b] + ty * h
        L2 = lz[b] + tz * h
        L0, L1, L2 = _roll_resist_v(L0, L1, L2, mr, h, R, j0, j1, j2)
        L0 += tx * h * k2
        L1 += ty * h * k2
        L2 += tz * h * k2
        L0, L1, L2 = _roll_resist_v(L0, L1, L2, mr * k2, h, R, j0, j1, j2)
        vx_[b] = vx
        vy_[b] = vy
        vz_[b] = vz
        lx[b] = L0
        ly[b] = L1
        lz[b] = L2
        # free rotation, 3-2-1-2-3 (see _free_rotation), on the body-frame momentum; not
        # moved: the same rotation by 0, so that w = R I^-1 R^T L
        l0 = R[0] * L0 + R[3] * L1 + R[6] * L2
        l1 = R[1] * L0 + R[4] * L1 + R[7] * L2
        l2 = R[2] * L0 + R[5] * L1 + R[8] * L2
        w, x, y, z = qw, qx, qy, qz
        w, x, y, z, l0, l1, l2, a1 = _axis_rotation_v(2, hh, w, x, y, z, l0, l1, l2, j2)
        w, x, y, z, l0, l1, l2, a2 = _axis_rotation_v(1, hh, w, x, y, z, l0, l1, l2, j1)
        w, x, y, z, l0, l1, l2, a3 = _axis_rotation_v(0, tau, w, x, y, z, l0, l1, l2, j0)
        w, x, y, z, l0, l1, l2, a4 = _axis_rotation_v(1, hh, w, x, y, z, l0, l1, l2, j1)
        w, x, y, z, l0, l1, l2, a5 = _axis_rotation_v(2, hh, w, x, y, z, l0, l1, l2, j2)
        nq = 1.0 / math.sqrt(w * w + x * x + y * y + z * z)
        big = _fmax(_fmax(_fmax(a1, a2), _fmax(a3, a4)), a5) > 0.1
        keep = big | (not moved)
        qw = qw if keep else w * nq
        qx = qx if keep else x * nq
        qy = qy if keep else y * nq
        qz = qz if keep else z * nq
        qw_[b] = qw
        qx_[b] = qx
        qy_[b] = qy
        qz_[b] = qz
        dtx = 0.0 if keep else dt
        px[b] += dtx * vx
        py[b] += dtx * vy
        pz[b] += dtx * vz
        # w = R I^-1 l, with l the momentum in the new body frame (= R^T L to rounding)
        R = quat_to_matrix(qw, qx, qy, qz)
        wx, wy, wz = _to_world(R, l0 * j0, l1 * j1, l2 * j2)
        r0[b], r1[b], r2[b] = R[0], R[1], R[2]
        r3[b], r4[b], r5[b] = R[3], R[4], R[5]
        r6[b], r7[b], r8[b] = R[6], R[7], R[8]
        wx_[b] = wx
        wy_[b] = wy
        wz_[b] = wz
        flag[b] = 1.0 if big and moved else 0.0


@njit(cache=True, error_model="numpy")
def _integrate_exact(dt, S, K, M, flag):
    """The flagged bodies of :func:`_integrate` (a sub-rotation of more than 0.2 rad): the
    free rotation with libm's cos and sin for large angles (:func:`_free_rotation`), then the
    drift, from their kicked momentum."""
    for b in range(S.shape[1]):
        if flag[b] == 0.0:
            continue
        j0, j1, j2 = K[KJ, b], K[KJ + 1, b], K[KJ + 2, b]
        qw, qx, qy, qz = S[SQ, b], S[SQ + 1, b], S[SQ + 2, b], S[SQ + 3, b]
        R = quat_to_matrix(qw, qx, qy, qz)
        qw, qx, qy, qz, l0, l1, l2 = _free_rotation(dt, qw, qx, qy, qz, R, S[SL, b],
                                                    S[SL + 1, b], S[SL + 2, b], j0, j1, j2)
        S[SQ, b], S[SQ + 1, b], S[SQ + 2, b], S[SQ + 3, b] = qw, qx, qy, qz
        for d in range(3):
            S[SX + d, b] += dt * S[SV + d, b]
        R = quat_to_matrix(qw, qx, qy, qz)
        wx, wy, wz = _to_world(R, l0 * j0, l1 * j1, l2 * j2)
        _store_motion(M, b, R, wx, wy, wz)


@njit(cache=True, error_model="numpy", parallel=True)
def _place_members(bchunks, moved, brange, S, M, rel, roff, pos, vel, omg, pos_build,
                   bmaxdisp):
    """Members follow their bodies (:func:`_move_members`), by the threads' chunks."""
    for c in prange(bchunks.shape[0] - 1):
        for b in range(bchunks[c], bchunks[c + 1]):
            R = (M[MR_, b], M[MR_ + 1, b], M[MR_ + 2, b], M[MR_ + 3, b], M[MR_ + 4, b],
                 M[MR_ + 5, b], M[MR_ + 6, b], M[MR_ + 7, b], M[MR_ + 8, b])
            dmax2 = _move_members(b, moved, brange, S[SX, b], S[SX + 1, b], S[SX + 2, b],
                                  S[SV, b], S[SV + 1, b], S[SV + 2, b], R, M[MW, b],
                                  M[MW + 1, b], M[MW + 2, b], rel, roff, pos, vel, omg,
                                  pos_build)
            if moved:
                bmaxdisp[b] = dmax2


@njit(cache=True, error_model="numpy")
def body_update(bchunks, mode, dt, gravity, brange, S, K, D, M, flag, rel, roff, pos, vel,
                omg, force, torque, rollm, pos_build, bmaxdisp):
    """Sum member loads into each body and integrate, as particle_update does for spheres.

    The body state is in rows (:func:`body_soa`): S, K, D, scratch M and flag.  mode 0:
    loads only; 1: loads, then the final half kick of the step; 2: loads, final half kick,
    then the next step's half kick, rotation and drift (fused); 3: the first half kick,
    rotation and drift of a run from the stored loads (no summation).  Members get the
    body's motion: x = X + R r, v = V + w x (R r), w.  bmaxdisp (nb,) gets each body's
    largest member (d / h)^2 since the last list build (integrate.skin_used2).  D's rolling
    row gets the sum of the members' type-A rolling resistance rollm (N m; a couple, no
    lever), applied by the type-A law after each kick of the angular momentum.  bchunks
    (T + 1,): the bodies of each thread (:func:`body_chunks`: those whose members the
    thread's particle chunk holds).
    """
    if mode != 3:
        _sum_loads(bchunks, gravity, brange, S, K, D, pos, force, torque, rollm)
    if mode == 0:
        return
    nkick = 1 if mode == 1 or mode == 3 else 2
    moved = mode >= 2
    _integrate(nkick, moved, dt, S[SX], S[SX + 1], S[SX + 2], S[SV], S[SV + 1], S[SV + 2], S[SL],
               S[SL + 1], S[SL + 2], S[SQ], S[SQ + 1], S[SQ + 2], S[SQ + 3], K, D, M[MR_],
               M[MR_ + 1], M[MR_ + 2], M[MR_ + 3], M[MR_ + 4], M[MR_ + 5], M[MR_ + 6], M[MR_ + 7],
               M[MR_ + 8], M[MW], M[MW + 1], M[MW + 2], flag)
    if moved and flag.max() > 0.0:
        _integrate_exact(dt, S, K, M, flag)
    _place_members(bchunks, moved, brange, S, M, rel, roff, pos, vel, omg, pos_build,
                   bmaxdisp)


@njit(cache=True, error_model="numpy")
def body_chunks(brange, chunks):
    """Body boundaries (T + 1,) matching the particle boundaries chunks (T + 1,): chunk c gets
    the bodies whose first member lies in its particle range (members are contiguous)."""
    nb = brange.shape[0]
    nc = chunks.shape[0] - 1
    out = np.empty(nc + 1, np.int64)
    out[0] = 0
    b = 0
    for c in range(1, nc):
        while b < nb and brange[b, 0] < chunks[c]:
            b += 1
        out[c] = b
    out[nc] = nb
    return out


@njit(inline="always")
def _move_members(b, moved, brange, X, Y, Z, VX, VY, VZ, R, wx, wy, wz, rel, roff, pos, vel,
                  omg, pos_build):
    """Members of body b follow it: x = X + R r (if moved), roff = R r, v = V + w x (R r),
    w; returns the largest member (d / h)^2 since the last list build (integrate.skin_used2;
    0 if not moved)."""
    dmax2 = 0.0
    for i in range(brange[b, 0], brange[b, 1]):
        a0, a1, a2 = rel[i, 0], rel[i, 1], rel[i, 2]
        rx = R[0] * a0 + R[1] * a1 + R[2] * a2
        ry = R[3] * a0 + R[4] * a1 + R[5] * a2
        rz = R[6] * a0 + R[7] * a1 + R[8] * a2
        roff[i, 0] = rx
        roff[i, 1] = ry
        roff[i, 2] = rz
        if moved:
            pos[i, 0] = X + rx
            pos[i, 1] = Y + ry
            pos[i, 2] = Z + rz
            d2 = skin_used2(pos, pos_build, i)
            if d2 > dmax2:
                dmax2 = d2
        vel[i, 0] = VX + wy * rz - wz * ry
        vel[i, 1] = VY + wz * rx - wx * rz
        vel[i, 2] = VZ + wx * ry - wy * rx
        omg[i, 0] = wx
        omg[i, 1] = wy
        omg[i, 2] = wz
    return dmax2


@njit(cache=True, error_model="numpy")
def place_members(brange, bpos, bvel, bang, bquat, binert, rel, roff, pos, vel, omg):
    """Set member positions and velocities from the body state (after a user edit)."""
    for b in range(bpos.shape[0]):
        R = quat_to_matrix(bquat[b, 0], bquat[b, 1], bquat[b, 2], bquat[b, 3])
        wx, wy, wz = _omega(R, bang[b, 0], bang[b, 1], bang[b, 2], 1.0 / binert[b, 0],
                            1.0 / binert[b, 1], 1.0 / binert[b, 2])
        _move_members(b, True, brange, bpos[b, 0], bpos[b, 1], bpos[b, 2], bvel[b, 0], bvel[b, 1],
                      bvel[b, 2], R, wx, wy, wz, rel, roff, pos, vel, omg, pos)


@njit(cache=True, error_model="numpy")
def body_kinetic_energy(bvel, bang, bquat, bmass, binert):
    """(translational, rotational) kinetic energy of the bodies, J."""
    et = 0.0
    er = 0.0
    for b in range(bvel.shape[0]):
        et += 0.5 * bmass[b] * (bvel[b, 0] ** 2 + bvel[b, 1] ** 2 + bvel[b, 2] ** 2)
        R = quat_to_matrix(bquat[b, 0], bquat[b, 1], bquat[b, 2], bquat[b, 3])
        L0, L1, L2 = bang[b, 0], bang[b, 1], bang[b, 2]
        b0 = R[0] * L0 + R[3] * L1 + R[6] * L2
        b1 = R[1] * L0 + R[4] * L1 + R[7] * L2
        b2 = R[2] * L0 + R[5] * L1 + R[8] * L2
        er += 0.5 * (b0 * b0 / binert[b, 0] + b1 * b1 / binert[b, 1] + b2 * b2 / binert[b, 2])
    return et, er
