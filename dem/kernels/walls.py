"""Closest points on wall elements (njit).

A wall is made of elements; each element is one row of a (n, 16) float64 parameter table and
an integer type code.  In the element's own (reference) frame:

PLANE     p0[0:3] n[3:6]                       infinite, one-sided half-space z' >= 0
RECT      c[0:3] u[3:6] v[6:9] hu[9] hv[10] n[11:14]   finite rectangle, both faces
CYLINDER  a[0:3] d[3:6] R[6] s0[7] s1[8]       lateral surface a + s d, s0 <= s <= s1
CONE      a[0:3] d[3:6] r0[6] r1[7] s0[8] s1[9] frustum, radius r0 at s0 to r1 at s1
DISK      c[0:3] n[3:6] rin[6] rout[7]         flat annulus (rin = 0: a disk)
TRIANGLE  v0[0:3] v1[3:6] v2[6:9] n[9:12]      one facet of a mesh, both faces

:func:`closest_point` returns the point q on the element nearest to p, the unit normal
pointing from the surface to p, the distance (signed for the one-sided plane) and whether q
lies on an edge or rim (used to avoid counting a mesh contact twice across a shared edge).
Lengths in metres.
"""
import math

import numpy as np
from numba import njit

PLANE = 0
RECT = 1
CYLINDER = 2
CONE = 3
DISK = 4
TRIANGLE = 5
N_PARAMS = 16
# the columns of a wall's wall-state row (Simulation._wstate, WALL_STATE_WIDTH columns)
WALL_DISP = 0       # 0:3 translation since time zero (m)
WALL_ROT = 3        # 3:12 rotation matrix since time zero, row-major
WALL_ANCHOR = 12    # 12:15 the point the wall rotates about, at time zero (m)
WALL_OMEGA = 15     # 15:18 angular velocity (rad/s)
WALL_VEL = 18       # 18:21 velocity (m/s)
WALL_ACTIVE = 21    # 1.0 while the wall is in the simulation, 0.0 after its removal time
WALL_ROTATED = 22   # 1.0 once the wall has turned (the rotation matrix is not the identity)
WALL_ANGLE = 23     # angle turned since time zero (rad)
WALL_STATE_WIDTH = 24


@njit(cache=True, error_model="numpy", inline="always")
def _clamp(x, lo, hi):
    if x < lo:
        return lo, True
    if x > hi:
        return hi, True
    return x, False


@njit(cache=True, error_model="numpy", inline="always")
def _finish(px, py, pz, qx, qy, qz, fnx, fny, fnz, edge):
    """Normal and distance from q to p; (fnx, fny, fnz) is the fallback when p lies on q."""
    dx = px - qx
    dy = py - qy
    dz = pz - qz
    dist = math.sqrt(dx * dx + dy * dy + dz * dz)
    if dist > 1e-300:
        inv = 1.0 / dist
        return qx, qy, qz, dx * inv, dy * inv, dz * inv, dist, edge
    return qx, qy, qz, fnx, fny, fnz, 0.0, edge


@njit(cache=True, error_model="numpy", inline="always")
def _radial(px, py, pz, ax, ay, az, dx, dy, dz):
    """Axial coordinate s, radial distance rho and radial unit vector of p about an axis."""
    rx = px - ax
    ry = py - ay
    rz = pz - az
    s = rx * dx + ry * dy + rz * dz
    rx -= s * dx
    ry -= s * dy
    rz -= s * dz
    rho = math.sqrt(rx * rx + ry * ry + rz * rz)
    if rho > 1e-300:
        return s, rho, rx / rho, ry / rho, rz / rho
    # on the axis: any radial direction perpendicular to d will do
    if abs(dx) < 0.9:
        ex, ey, ez = 0.0, -dz, dy
    else:
        ex, ey, ez = dz, 0.0, -dx
    n = math.sqrt(ex * ex + ey * ey + ez * ez)
    return s, 0.0, ex / n, ey / n, ez / n


@njit(cache=True, error_model="numpy", inline="always")
def _triangle(px, py, pz, p):
    """Closest point on a triangle (Ericson, Real-Time Collision Detection, 5.1.5)."""
    ax, ay, az = p[0], p[1], p[2]
    bx, by, bz = p[3], p[4], p[5]
    cx, cy, cz = p[6], p[7], p[8]
    abx, aby, abz = bx - ax, by - ay, bz - az
    acx, acy, acz = cx - ax, cy - ay, cz - az
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return ax, ay, az, True
    bpx, bpy, bpz = px - bx, py - by, pz - bz
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return bx, by, bz, True
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        return ax + v * abx, ay + v * aby, az + v * abz, True
    cpx, cpy, cpz = px - cx, py - cy, pz - cz
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:
        return cx, cy, cz, True
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        return ax + w * acx, ay + w * acy, az + w * acz, True
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return bx + w * (cx - bx), by + w * (cy - by), bz + w * (cz - bz), True
    denom = 1.0 / (va + vb + vc)
    v = vb * denom
    w = vc * denom
    return (ax + abx * v + acx * w, ay + aby * v + acy * w, az + abz * v + acz * w, False)


@njit(cache=True, error_model="numpy", inline="always")
def closest_point(etype, p, px, py, pz):
    """(qx, qy, qz, nx, ny, nz, dist, on_edge) of point p against element parameters p."""
    if etype == PLANE:
        nx, ny, nz = p[3], p[4], p[5]
        d = (px - p[0]) * nx + (py - p[1]) * ny + (pz - p[2]) * nz
        return px - d * nx, py - d * ny, pz - d * nz, nx, ny, nz, d, False
    if etype == CYLINDER:
        s, rho, ex, ey, ez = _radial(px, py, pz, p[0], p[1], p[2], p[3], p[4], p[5])
        sc, edge = _clamp(s, p[7], p[8])
        R = p[6]
        qx = p[0] + sc * p[3] + R * ex
        qy = p[1] + sc * p[4] + R * ey
        qz = p[2] + sc * p[5] + R * ez
        sgn = 1.0 if rho >= R else -1.0
        return _finish(px, py, pz, qx, qy, qz, sgn * ex, sgn * ey, sgn * ez, edge)
    if etype == DISK:
        nx, ny, nz = p[3], p[4], p[5]
        rx, ry, rz = px - p[0], py - p[1], pz - p[2]
        h = rx * nx + ry * ny + rz * nz
        rx -= h * nx
        ry -= h * ny
        rz -= h * nz
        rho = math.sqrt(rx * rx + ry * ry + rz * rz)
        rc, edge = _clamp(rho, p[6], p[7])
        if rho > 1e-300:
            f = rc / rho
        else:   # on the axis: over a hole, the nearest rim point lies in any direction
            f = rc
            if abs(nx) < 0.9:
                rx, ry, rz = 0.0, -nz, ny
            else:
                rx, ry, rz = nz, 0.0, -nx
            ln = math.sqrt(rx * rx + ry * ry + rz * rz)
            rx, ry, rz = rx / ln, ry / ln, rz / ln
        sgn = 1.0 if h >= 0.0 else -1.0
        return _finish(px, py, pz, p[0] + f * rx, p[1] + f * ry, p[2] + f * rz,
                       sgn * nx, sgn * ny, sgn * nz, edge)
    if etype == CONE:
        s, rho, ex, ey, ez = _radial(px, py, pz, p[0], p[1], p[2], p[3], p[4], p[5])
        s0, s1, r0, r1 = p[8], p[9], p[6], p[7]
        ls = s1 - s0
        lr = r1 - r0
        t = ((s - s0) * ls + (rho - r0) * lr) / (ls * ls + lr * lr)
        t, edge = _clamp(t, 0.0, 1.0)
        sq = s0 + t * ls
        rq = r0 + t * lr
        qx = p[0] + sq * p[3] + rq * ex
        qy = p[1] + sq * p[4] + rq * ey
        qz = p[2] + sq * p[5] + rq * ez
        # fallback normal: the cone's surface normal in the (s, rho) plane
        ln = math.sqrt(ls * ls + lr * lr)
        ns, nr = -lr / ln, ls / ln
        return _finish(px, py, pz, qx, qy, qz, ns * p[3] + nr * ex, ns * p[4] + nr * ey,
                       ns * p[5] + nr * ez, edge)
    if etype == RECT:
        rx, ry, rz = px - p[0], py - p[1], pz - p[2]
        a, ea = _clamp(rx * p[3] + ry * p[4] + rz * p[5], -p[9], p[9])
        b, eb = _clamp(rx * p[6] + ry * p[7] + rz * p[8], -p[10], p[10])
        h = rx * p[11] + ry * p[12] + rz * p[13]
        sgn = 1.0 if h >= 0.0 else -1.0
        return _finish(px, py, pz, p[0] + a * p[3] + b * p[6], p[1] + a * p[4] + b * p[7],
                       p[2] + a * p[5] + b * p[8], sgn * p[11], sgn * p[12], sgn * p[13],
                       ea or eb)
    # TRIANGLE
    qx, qy, qz, edge = _triangle(px, py, pz, p)
    h = (px - p[0]) * p[9] + (py - p[1]) * p[10] + (pz - p[2]) * p[11]
    sgn = 1.0 if h >= 0.0 else -1.0
    return _finish(px, py, pz, qx, qy, qz, sgn * p[9], sgn * p[10], sgn * p[11], edge)


@njit(cache=True, error_model="numpy")
def closest_point_called(etype, p, px, py, pz):
    """closest_point, compiled once as a function of its own and called, not inlined: the
    whole geometry of every element type inlined into a parallel loop's body made Numba's
    parfor passes take about 14 s for each kernel that holds it, in every combination of
    contact laws (`tests/dem/test_walls.py` checks that both give the same bits)."""
    return closest_point(etype, p, px, py, pz)


@njit(cache=True, error_model="numpy")
def element_boxes(etype, eparam):
    """Axis-aligned bounding box (ne, 6: lo xyz, hi xyz) of every element in its wall's
    reference frame (infinite for a plane): the wall list tests a particle against the box
    before the closest point, which most particles of a device are far from."""
    ne = etype.shape[0]
    box = np.empty((ne, 6))
    for e in range(ne):
        p = eparam[e]
        t = etype[e]
        if t == PLANE:
            for d in range(3):
                box[e, d] = -np.inf
                box[e, 3 + d] = np.inf
        elif t == RECT:
            for d in range(3):
                ext = abs(p[3 + d]) * p[9] + abs(p[6 + d]) * p[10]
                box[e, d] = p[d] - ext
                box[e, 3 + d] = p[d] + ext
        elif t == CYLINDER or t == CONE:
            s0, s1, r = (p[7], p[8], p[6]) if t == CYLINDER else (p[8], p[9], max(p[6], p[7]))
            for d in range(3):
                a0 = p[d] + s0 * p[3 + d]
                a1 = p[d] + s1 * p[3 + d]
                box[e, d] = min(a0, a1) - r
                box[e, 3 + d] = max(a0, a1) + r
        elif t == DISK:
            for d in range(3):
                box[e, d] = p[d] - p[7]
                box[e, 3 + d] = p[d] + p[7]
        else:   # TRIANGLE
            for d in range(3):
                box[e, d] = min(p[d], p[3 + d], p[6 + d])
                box[e, 3 + d] = max(p[d], p[3 + d], p[6 + d])
    return box


@njit(cache=True, error_model="numpy", inline="always")
def to_wall_frame(wstate, w, px, py, pz):
    """World point -> the wall's reference frame (undo its translation and rotation)."""
    ax, ay, az = wstate[w, WALL_ANCHOR], wstate[w, WALL_ANCHOR + 1], wstate[w, WALL_ANCHOR + 2]
    x = px - wstate[w, WALL_DISP] - ax
    y = py - wstate[w, WALL_DISP + 1] - ay
    z = pz - wstate[w, WALL_DISP + 2] - az
    if wstate[w, WALL_ROTATED] == 0.0:
        return x + ax, y + ay, z + az
    # R^T (p - a - disp) + a
    r = WALL_ROT
    return (wstate[w, r] * x + wstate[w, r + 3] * y + wstate[w, r + 6] * z + ax,
            wstate[w, r + 1] * x + wstate[w, r + 4] * y + wstate[w, r + 7] * z + ay,
            wstate[w, r + 2] * x + wstate[w, r + 5] * y + wstate[w, r + 8] * z + az)


@njit(cache=True, error_model="numpy", inline="always")
def rotate_to_world(wstate, w, x, y, z):
    """A vector of the wall's reference frame turned into the world frame: R v."""
    r = WALL_ROT
    return (wstate[w, r] * x + wstate[w, r + 1] * y + wstate[w, r + 2] * z,
            wstate[w, r + 3] * x + wstate[w, r + 4] * y + wstate[w, r + 5] * z,
            wstate[w, r + 6] * x + wstate[w, r + 7] * y + wstate[w, r + 8] * z)


@njit(cache=True, error_model="numpy")
def wall_overlaps(pos, rad, etype, eparam, ewall, wstate):
    """Largest overlap (m) of each particle with any element of an active wall, and which."""
    n = pos.shape[0]
    over = np.zeros(n)
    which = np.full(n, -1, np.int64)
    for i in range(n):
        for e in range(etype.shape[0]):
            w = ewall[e]
            if wstate[w, WALL_ACTIVE] == 0.0:
                continue
            px, py, pz = to_wall_frame(wstate, w, pos[i, 0], pos[i, 1], pos[i, 2])
            r = closest_point(etype[e], eparam[e], px, py, pz)
            o = rad[i] - r[6]
            if o > over[i]:
                over[i] = o
                which[i] = e
    return over, which


@njit(cache=True, error_model="numpy")
def update_walls(t, dt, wstate, vel_t, vel_v, nseg, remove_t, axis_dir, omega):
    """Move walls from t to t + dt: piecewise-constant velocity, rotation, removal."""
    tm = t + 0.5 * dt
    for w in range(wstate.shape[0]):
        s = 0
        for k in range(nseg[w]):
            if vel_t[w, k] <= tm:
                s = k
        vx, vy, vz = 0.0, 0.0, 0.0
        if nseg[w] > 0 and vel_t[w, 0] <= tm:
            vx, vy, vz = vel_v[w, s, 0], vel_v[w, s, 1], vel_v[w, s, 2]
        wstate[w, WALL_VEL] = vx
        wstate[w, WALL_VEL + 1] = vy
        wstate[w, WALL_VEL + 2] = vz
        wstate[w, WALL_DISP] += vx * dt
        wstate[w, WALL_DISP + 1] += vy * dt
        wstate[w, WALL_DISP + 2] += vz * dt
        wstate[w, WALL_ACTIVE] = 1.0 if t + dt < remove_t[w] else 0.0
        if omega[w] != 0.0:
            theta = wstate[w, WALL_ANGLE] + omega[w] * dt
            wstate[w, WALL_ANGLE] = theta
            ux, uy, uz = axis_dir[w, 0], axis_dir[w, 1], axis_dir[w, 2]
            cs = math.cos(theta)
            sn = math.sin(theta)
            oc = 1.0 - cs
            # Rodrigues' rotation matrix, row-major
            wstate[w, WALL_ROT] = cs + ux * ux * oc
            wstate[w, WALL_ROT + 1] = ux * uy * oc - uz * sn
            wstate[w, WALL_ROT + 2] = ux * uz * oc + uy * sn
            wstate[w, WALL_ROT + 3] = uy * ux * oc + uz * sn
            wstate[w, WALL_ROT + 4] = cs + uy * uy * oc
            wstate[w, WALL_ROT + 5] = uy * uz * oc - ux * sn
            wstate[w, WALL_ROT + 6] = uz * ux * oc - uy * sn
            wstate[w, WALL_ROT + 7] = uz * uy * oc + ux * sn
            wstate[w, WALL_ROT + 8] = cs + uz * uz * oc
            wstate[w, WALL_OMEGA] = omega[w] * ux
            wstate[w, WALL_OMEGA + 1] = omega[w] * uy
            wstate[w, WALL_OMEGA + 2] = omega[w] * uz
            wstate[w, WALL_ROTATED] = 1.0


@njit(cache=True, error_model="numpy")
def wall_shift(wstate, wbuild, extent):
    """Largest displacement of any wall surface point since the last list build (m)."""
    m = 0.0
    for w in range(wstate.shape[0]):
        dx = wstate[w, WALL_DISP] - wbuild[w, 0]
        dy = wstate[w, WALL_DISP + 1] - wbuild[w, 1]
        dz = wstate[w, WALL_DISP + 2] - wbuild[w, 2]
        turn = abs(wstate[w, WALL_ANGLE] - wbuild[w, 3])
        d = math.sqrt(dx * dx + dy * dy + dz * dz) + turn * extent[w]
        if d > m:
            m = d
    return m
