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
def _roll_resist(L0, L1, L2, mroll, h, R, j0, j1, j2):
    """Angular momentum (world frame) after the type-A rolling resistance of magnitude mroll
    (N m, the sum over the body's contacts) over a half step h: a torque -mroll u along the
    body's rotation u = w / |w|, cut so that it can at most stop the rotation about u
    (w_new . u >= 0), never reverse it: the Coulomb-type law applied implicitly (see
    dem/contact/rolling.py, constant_torque).  R: the orientation, j0..j2 the inverse
    principal moments.  Worked in the body frame, where I^-1 is diagonal: w_b = l / I,
    u_b = w_b / |w|, and dw . u per unit angular impulse along u is u_b^T I^-1 u_b."""
    l0 = R[0] * L0 + R[3] * L1 + R[6] * L2
    l1 = R[1] * L0 + R[4] * L1 + R[7] * L2
    l2 = R[2] * L0 + R[5] * L1 + R[8] * L2
    b0, b1, b2 = l0 * j0, l1 * j1, l2 * j2
    w2 = b0 * b0 + b1 * b1 + b2 * b2
    if w2 == 0.0:
        return L0, L1, L2
    w = math.sqrt(w2)
    iw = 1.0 / w
    u0, u1, u2 = b0 * iw, b1 * iw, b2 * iw
    q = u0 * u0 * j0 + u1 * u1 * j1 + u2 * u2 * j2
    dl = h * mroll
    if dl * q > w:
        dl = w / q
    # back to the world frame: L - dl R u_b
    return (L0 - dl * (R[0] * u0 + R[1] * u1 + R[2] * u2),
            L1 - dl * (R[3] * u0 + R[4] * u1 + R[5] * u2),
            L2 - dl * (R[6] * u0 + R[7] * u1 + R[8] * u2))


@njit(inline="always")
def _cos_sin(x):
    """(cos x, sin x).  Per step a body turns by a small angle (|x| ~ 1e-3 rad), where a
    short Taylor series is exact to rounding: to x^5 / x^6 for |x| <= 0.005 and to x^9 /
    x^10 for |x| <= 0.1 (the first term left out is below 4e-18 relative).  With five axis
    rotations per body and step, libm's cos and sin were a quarter of the rotation's cost
    (measured: 84 -> 65 ns per body)."""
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


@njit(cache=True, error_model="numpy", parallel=True, fastmath=True)
def body_update(bchunks, mode, dt, gravity, brange, bpos, bvel, bang, bquat, bmass, binert, bforce,
                btorque, broll, rel, roff, pos, vel, omg, force, torque, rollm, pos_build,
                bmaxdisp):
    """Sum member loads into each body and integrate, as particle_update does for spheres.

    mode 0: loads only; 1: loads, then the final half kick of the step; 2: loads, final
    half kick, then the next step's half kick, rotation and drift (fused); 3: the first half
    kick, rotation and drift of a run from the stored loads (no summation).  Members get
    the body's motion: x = X + R r, v = V + w x (R r), w.  bmaxdisp (nb,) gets each body's
    largest member displacement^2 since the last list build.  broll (nb,) gets the sum of
    the members' type-A rolling resistance rollm (N m; a couple, no lever), applied by
    _roll_resist after each kick of the angular momentum.  bchunks (T + 1,): the bodies of
    each thread (:func:`body_chunks`: those whose members the thread's particle chunk holds).
    """
    h = 0.5 * dt
    for c in prange(bchunks.shape[0] - 1):
        for b in range(bchunks[c], bchunks[c + 1]):
            m = bmass[b]
            if mode != 3:
                fx = m * gravity[0]
                fy = m * gravity[1]
                fz = m * gravity[2]
                tx = 0.0
                ty = 0.0
                tz = 0.0
                mr = 0.0
                X, Y, Z = bpos[b, 0], bpos[b, 1], bpos[b, 2]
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
                bforce[b, 0] = fx
                bforce[b, 1] = fy
                bforce[b, 2] = fz
                btorque[b, 0] = tx
                btorque[b, 1] = ty
                btorque[b, 2] = tz
                broll[b] = mr
            if mode == 0:
                continue
            fx, fy, fz = bforce[b, 0], bforce[b, 1], bforce[b, 2]
            tx, ty, tz = btorque[b, 0], btorque[b, 1], btorque[b, 2]
            im = h / m
            j0, j1, j2 = 1.0 / binert[b, 0], 1.0 / binert[b, 1], 1.0 / binert[b, 2]
            nkick = 1 if mode == 1 or mode == 3 else 2
            mr = broll[b]
            qw, qx, qy, qz = bquat[b, 0], bquat[b, 1], bquat[b, 2], bquat[b, 3]
            R = quat_to_matrix(qw, qx, qy, qz)      # the orientation the loads were evaluated at
            vx, vy, vz = bvel[b, 0], bvel[b, 1], bvel[b, 2]
            L0, L1, L2 = bang[b, 0], bang[b, 1], bang[b, 2]
            for _ in range(nkick):
                vx += fx * im
                vy += fy * im
                vz += fz * im
                L0 += tx * h
                L1 += ty * h
                L2 += tz * h
                if mr > 0.0:
                    L0, L1, L2 = _roll_resist(L0, L1, L2, mr, h, R, j0, j1, j2)
            bvel[b, 0], bvel[b, 1], bvel[b, 2] = vx, vy, vz
            bang[b, 0], bang[b, 1], bang[b, 2] = L0, L1, L2
            moved = mode >= 2
            if moved:
                qw, qx, qy, qz, l0, l1, l2 = _free_rotation(dt, qw, qx, qy, qz, R, L0, L1, L2,
                                                            j0, j1, j2)
                bquat[b, 0], bquat[b, 1], bquat[b, 2], bquat[b, 3] = qw, qx, qy, qz
                bpos[b, 0] += dt * vx
                bpos[b, 1] += dt * vy
                bpos[b, 2] += dt * vz
                R = quat_to_matrix(qw, qx, qy, qz)
                # w = R I^-1 l with l the momentum in the new body frame (= R^T L to rounding)
                wx, wy, wz = _to_world(R, l0 * j0, l1 * j1, l2 * j2)
            else:
                wx, wy, wz = _omega(R, L0, L1, L2, j0, j1, j2)
            dmax2 = _move_members(b, moved, brange, bpos, bvel, R, wx, wy, wz, rel, roff, pos, vel,
                                  omg, pos_build)
            if moved:
                bmaxdisp[b] = dmax2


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
def _move_members(b, moved, brange, bpos, bvel, R, wx, wy, wz, rel, roff, pos, vel, omg,
                  pos_build):
    """Members of body b follow it: x = X + R r (if moved), roff = R r, v = V + w x (R r),
    w; returns the largest member displacement^2 since the last list build (0 if not
    moved)."""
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
            pos[i, 0] = bpos[b, 0] + rx
            pos[i, 1] = bpos[b, 1] + ry
            pos[i, 2] = bpos[b, 2] + rz
            ex = pos[i, 0] - pos_build[i, 0]
            ey = pos[i, 1] - pos_build[i, 1]
            ez = pos[i, 2] - pos_build[i, 2]
            d2 = ex * ex + ey * ey + ez * ez
            if d2 > dmax2:
                dmax2 = d2
        vel[i, 0] = bvel[b, 0] + wy * rz - wz * ry
        vel[i, 1] = bvel[b, 1] + wz * rx - wx * rz
        vel[i, 2] = bvel[b, 2] + wx * ry - wy * rx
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
        _move_members(b, True, brange, bpos, bvel, R, wx, wy, wz, rel, roff, pos, vel, omg, pos)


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
