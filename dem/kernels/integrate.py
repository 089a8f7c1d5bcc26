"""Velocity-Verlet integration of free particles: the parts of the time step that do not
depend on the contact laws, so that they are compiled once and not again for each
combination of laws (`dem/contact_model.py` writes a step kernel per combination)."""
import math

from numba import njit, prange


@njit(inline="always")
def skin_used2(pos, pos_build, i):
    """(d_i / h_i)^2: particle i's displacement since the last list build in its half skin
    h_i (pos_build (N, 4): the position at the build and 1 / h_i^2)."""
    ex = pos[i, 0] - pos_build[i, 0]
    ey = pos[i, 1] - pos_build[i, 1]
    ez = pos[i, 2] - pos_build[i, 2]
    return (ex * ex + ey * ey + ez * ez) * pos_build[i, 3]


@njit(inline="always")
def _spin_kick(wx, wy, wz, tx, ty, tz, mroll, ii):
    """Half kick of a sphere's spin: by the torque (tx, ty, tz), then by the type-A rolling
    resistance of magnitude mroll (N m, the sum over its contacts), ii = (dt / 2) / I.  The
    resistance opposes the spin it finds and can at most stop it within the half step: the
    Coulomb-type law applied implicitly (see dem/contact/rolling.py, constant_torque)."""
    wx += tx * ii
    wy += ty * ii
    wz += tz * ii
    if mroll > 0.0:
        w = math.sqrt(wx * wx + wy * wy + wz * wz)
        d = mroll * ii
        s = 1.0 - d / w if w > d else 0.0
        wx *= s
        wy *= s
        wz *= s
    return wx, wy, wz


@njit(cache=True, error_model="numpy", parallel=True)
def kick_drift(pos, vel, omg, mass, inertia, force, torque, rollm, dt, pchunks, pos_build,
               maxdisp, body):
    """First half kick and drift of a step (only at the start of a run() call); clump
    members are moved by bodies.body_update."""
    h = 0.5 * dt
    for c in prange(pchunks.shape[0] - 1):
        dmax2 = 0.0
        for i in range(pchunks[c], pchunks[c + 1]):
            if body[i] >= 0:
                continue
            im = h / mass[i]
            ii = h / inertia[i]
            omg[i, 0], omg[i, 1], omg[i, 2] = _spin_kick(omg[i, 0], omg[i, 1], omg[i, 2],
                                                         torque[i, 0], torque[i, 1],
                                                         torque[i, 2], rollm[i], ii)
            for d in range(3):
                vel[i, d] += force[i, d] * im
                pos[i, d] += dt * vel[i, d]
            d2 = skin_used2(pos, pos_build, i)
            if d2 > dmax2:
                dmax2 = d2
        maxdisp[c] = dmax2
