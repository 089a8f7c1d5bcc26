"""The time step: contact loops and velocity-Verlet integration, for one slot combination.

This file is a template as well as a module.  The three ``# slot:`` import lines choose the
contact laws; :mod:`dem.contact_model` writes a copy of this file with other imports for
each combination a simulation asks for, so that every combination is one compiled,
disk-cached kernel with the sub-laws inlined (Numba cannot cache a kernel that receives its
sub-laws as function arguments or closure variables: it recompiles them in every process).
Imported as it is, the module is the Hertz / history / cdt combination.

Order of one step (velocity Verlet, as LIGGGHTS' nve/sphere):
  1. half kick and drift of every particle (fused with 5 of the previous step);
  2. walls moved to the new time;
  3. neighbour lists rebuilt if the displacements could have closed the skin;
  4. pair forces over the half list, written to per-thread buffers (no shared scatter);
  5. per particle: buffers summed, gravity and wall contacts added, half kick.
The chunks of a parallel loop are fixed by the thread count, so the same inputs and thread
count give bit-identical results.
"""
import math

import numpy as np
from numba import njit, prange

from dem.contact.normal import hertz as normal_law  # slot: normal
from dem.contact.tangential import history as tangential_law  # slot: tangential
from dem.contact.rolling import cdt as rolling_law  # slot: rolling
from dem.kernels.bodies import body_aos, body_chunks, body_soa, body_update
from dem.kernels.bonds import bond_forces
from dem.kernels.integrate import _spin_kick, kick_drift, skin_used2
from dem.kernels.neighbours import (build_pair_list_skins, build_wall_list_skins, carry_history,
                                    set_half_skins, work_chunks)
from dem.kernels.prefetch import prefetch_row
from dem.kernels.walls import (WALL_ACTIVE, WALL_ANCHOR, WALL_ANGLE, WALL_DISP, WALL_OMEGA,
                               WALL_VEL, WALL_ROTATED, closest_point_called, rotate_to_world,
                               to_wall_frame, update_walls, wall_shift)
from dem.materials import (DAMP_N, DAMP_T, E_EFF, ETA_R, G_EFF, L_R, LEVER_KIND, MU,
                           MU_R)

MAX_WALL_CONTACTS = 8      # simultaneous wall contacts kept per particle (history slots)
# Pair buffers are tracked in blocks of 2**BLOCK_SHIFT particles: a chunk marks the blocks it
# wrote, and the per-particle pass reads (and zeroes) only those of the other chunks' buffers
BLOCK_SHIFT = 4
# How far ahead the pair loops ask the cache for a partner's rows (dem/kernels/prefetch.py):
# list entries in the sweep, touching pairs in the contact laws.  Far enough for a row to
# arrive from L2 while the contacts in between are computed, near enough that it is still in
# L1 when its contact comes (measured: docs/performance.md, "The prefetch")
SWEEP_PREFETCH_AHEAD = 16
PAIR_PREFETCH_AHEAD = 8


@njit(inline="always")
def _lever(roff, i, a, ux, uy, uz):
    """Distance (m) from the centre of mass of sphere i's body to its contact point, which
    lies at a along the unit vector u from the sphere's centre: a for a free sphere, |roff_i
    + a u| for a clump member.  SPEC's rolling friction (type A, the commercial package's)
    takes R_i from the particle's centre of mass, and a multi-sphere seed is one particle."""
    ox = roff[i, 0]
    oy = roff[i, 1]
    oz = roff[i, 2]
    if ox == 0.0 and oy == 0.0 and oz == 0.0:
        return a
    ox += a * ux
    oy += a * uy
    oz += a * uz
    return math.sqrt(ox * ox + oy * oy + oz * oz)


@njit(cache=True, error_model="numpy", parallel=True)
def pair_forces(pos, vel, omg, rad, mass, mat, start, nbr, hist, hroll, chunks, table,
                dt, ftbuf, counts, cidx, crow, cgeo, roff, dirty, touched):
    """Forces and torques of every pair in contact, into per-chunk buffers ftbuf (T, N, 8):
    force in columns 0-2, torque in 3-5, the magnitude of the type-A rolling resistance in 6
    (applied by the integrator), 7 unused (one 64-byte line per particle and contact side).

    Two passes per chunk: a branch-free sweep of the Verlet list that writes the indices of
    the touching pairs into cidx/crow (half of the list entries touch, at random, so a
    branch on it would be mispredicted every other entry), then the contact laws in one
    flat loop over the touching pairs (a loop per row pays for its short random trip
    counts).  cidx, crow (M,) int32 and cgeo (M, 4) (the sweep's dx, dy, dz, d^2, reused by
    the contact laws) are scratch.  roff (N, 3):
    each sphere's offset from its clump's centre of mass (zero for a free sphere), for the
    lever of rolling friction.  dirty (T, N / 2**BLOCK_SHIFT + 1) uint8: chunk c sets
    dirty[c, i >> BLOCK_SHIFT] for every particle i it writes (cleared here first: the
    per-particle pass has read and zeroed the blocks of the previous step).  touched (M,)
    uint8: 1 where the list entry touched at the last evaluation (only such an entry can hold
    a history), updated here; 1 for every entry of a new list (its first sweep then zeroes
    the history of every entry not touching, which is zero already).
    """
    nchunk = chunks.shape[0] - 1
    has_hroll = hroll.shape[0] > 0
    for c in prange(nchunk):
        fb = ftbuf[c]
        dflag = dirty[c]
        dflag[:] = 0
        base = start[chunks[c]]
        # the sweep on unsigned indices: a signed index may be negative, which Numba wraps
        # around, and that keeps LLVM from treating the loads of a row as a plain stream
        # (neighbours._scan_half; docs/performance.md)
        nend = np.uint64(start[chunks[c + 1]])
        ahead = np.uint64(SWEEP_PREFETCH_AHEAD)
        m = np.uint64(base)
        for i in range(chunks[c], chunks[c + 1]):
            xi, yi, zi, ri = pos[i, 0], pos[i, 1], pos[i, 2], rad[i]
            for k in range(np.uint64(start[i]), np.uint64(start[i + 1])):
                j = np.uint64(nbr[k])
                if k + ahead < nend:
                    prefetch_row(pos, nbr[k + ahead])
                dx = xi - pos[j, 0]
                dy = yi - pos[j, 1]
                dz = zi - pos[j, 2]
                rsum = ri + rad[j]
                d2 = dx * dx + dy * dy + dz * dz
                touching = d2 < rsum * rsum
                cidx[m] = k
                crow[m] = i
                cgeo[m, 0] = dx
                cgeo[m, 1] = dy
                cgeo[m, 2] = dz
                cgeo[m, 3] = d2
                m += np.uint64(touching)
                # a contact that ended forgets its history (rare: one well-predicted branch).
                # A byte an entry says which entries can hold one, so the sweep need not read
                # every entry's three history values (24 bytes) to find them
                if touched[k] > touching:
                    for d in range(3):
                        hist[k, d] = 0.0
                        if has_hroll:
                            hroll[k, d] = 0.0
                touched[k] = touching
        mend = np.int64(m)
        counts[c, 0] = mend - base
        for q in range(base, mend):
            k = cidx[q]
            i = crow[q]
            j = nbr[k]
            if q + PAIR_PREFETCH_AHEAD < mend:
                jp = nbr[cidx[q + PAIR_PREFETCH_AHEAD]]
                prefetch_row(pos, jp)
                prefetch_row(vel, jp)
                prefetch_row(omg, jp)
                prefetch_row(rad, jp)
                prefetch_row(mass, jp)
                prefetch_row(mat, jp)
                prefetch_row(roff, jp)
                prefetch_row(fb, jp)
            ri = rad[i]
            rj = rad[j]
            dx = cgeo[q, 0]
            dy = cgeo[q, 1]
            dz = cgeo[q, 2]
            rsum = ri + rj
            d = math.sqrt(cgeo[q, 3])
            inv = 1.0 / d
            nx, ny, nz = dx * inv, dy * inv, dz * inv
            delta = rsum - d
            ai = ri - 0.5 * delta
            aj = rj - 0.5 * delta
            r_eff = ri * rj / rsum
            m_eff = mass[i] * mass[j] / (mass[i] + mass[j])
            mi = mat[i]
            mj = mat[j]
            e_eff = table[mi, mj, E_EFF]
            g_eff = table[mi, mj, G_EFF]
            # relative velocity of i's contact point with respect to j's
            wx = ai * omg[i, 0] + aj * omg[j, 0]
            wy = ai * omg[i, 1] + aj * omg[j, 1]
            wz = ai * omg[i, 2] + aj * omg[j, 2]
            vx = vel[i, 0] - vel[j, 0] - (wy * nz - wz * ny)
            vy = vel[i, 1] - vel[j, 1] - (wz * nx - wx * nz)
            vz = vel[i, 2] - vel[j, 2] - (wx * ny - wy * nx)
            vn = vx * nx + vy * ny + vz * nz
            vtx, vty, vtz = vx - vn * nx, vy - vn * ny, vz - vn * nz
            fn, fn_el, kn = normal_law(delta, vn, r_eff, m_eff, e_eff, table[mi, mj, DAMP_N])
            ftx, fty, ftz = tangential_law(hist, k, nx, ny, nz, vtx, vty, vtz, delta, r_eff,
                                           m_eff, g_eff, table[mi, mj, DAMP_T],
                                           table[mi, mj, MU], fn, dt)
            # equivalent rolling inertia of the pair (spheres: I + m a^2 = 7/5 m a^2 each)
            i_roll = 1.0 / (1.0 / (1.4 * mass[i] * ai * ai) + 1.0 / (1.4 * mass[j] * aj * aj))
            li = _lever(roff, i, ai, -nx, -ny, -nz)
            lj = _lever(roff, j, aj, nx, ny, nz)
            tix, tiy, tiz, tjx, tjy, tjz, mri, mrj = rolling_law(
                hroll, k, nx, ny, nz, omg[i, 0], omg[i, 1], omg[i, 2], omg[j, 0], omg[j, 1],
                omg[j, 2], li, lj, ai, aj, r_eff, table[mi, mj, MU_R], table[mi, mj, ETA_R],
                table[mi, mj, L_R], table[mi, mj, LEVER_KIND], i_roll, fn_el, kn, dt)
            fx = fn * nx + ftx
            fy = fn * ny + fty
            fz = fn * nz + ftz
            fb[i, 0] += fx
            fb[i, 1] += fy
            fb[i, 2] += fz
            fb[j, 0] -= fx
            fb[j, 1] -= fy
            fb[j, 2] -= fz
            # n x ft; torque_i = -a_i n x ft, torque_j = -a_j n x ft
            cx = ny * ftz - nz * fty
            cy = nz * ftx - nx * ftz
            cz = nx * fty - ny * ftx
            fb[i, 3] += tix - ai * cx
            fb[i, 4] += tiy - ai * cy
            fb[i, 5] += tiz - ai * cz
            fb[j, 3] += tjx - aj * cx
            fb[j, 4] += tjy - aj * cy
            fb[j, 5] += tjz - aj * cz
            fb[i, 6] += mri
            fb[j, 6] += mrj
            dflag[i >> BLOCK_SHIFT] = 1
            dflag[j >> BLOCK_SHIFT] = 1


@njit(cache=True, error_model="numpy", parallel=True)
def particle_update(mode, pos, vel, omg, rad, mass, inertia, mat, force, torque, rollm, ftbuf,
                    gravity, dt, wstart, welem, etype, eparam, ewall, wstate, wmat, table,
                    wslot, wnslot, whist, whroll, wforce_buf, wtorque_buf, pchunks, counts,
                    pos_build, maxdisp, cand, cand_f, body, roff, dirty):
    """Per particle: sum pair buffers, add gravity and wall contacts, integrate.

    mode 0: forces only; 1: forces then final half kick; 2: final half kick, then the next
    step's half kick and drift (fused), tracking the displacement since the last list build.
    Clump members (body[i] >= 0) get their contact loads only (no gravity, no motion):
    bodies.body_update sums them into the body and moves the members.  rollm (N,) gets the
    magnitude of each sphere's type-A rolling resistance (N m), which the kicks apply.
    Of the pair buffers only the blocks marked in dirty are read (and zeroed): the others
    are zero (pair_forces).
    """
    nchunk = pchunks.shape[0] - 1
    nbuf = ftbuf.shape[0]
    h = 0.5 * dt
    has_hroll = whroll.shape[0] > 0
    kw = whist.shape[1]
    # (N * slots, 3) views made once: a view per contact inside the loop costs reference counts
    whist2 = whist.reshape((whist.shape[0] * kw, 3))
    whroll2 = whroll.reshape((whroll.shape[0] * kw, 3))
    for c in prange(nchunk):
        nwall = 0
        dmax2 = 0.0
        wfb = wforce_buf[c]
        wtb = wtorque_buf[c]
        ce = cand[c]
        cf = cand_f[c]
        for i in range(pchunks[c], pchunks[c + 1]):
            mi = mass[i]
            free = body[i] < 0
            mg = mi if free else 0.0
            fx = mg * gravity[0]
            fy = mg * gravity[1]
            fz = mg * gravity[2]
            tx = 0.0
            ty = 0.0
            tz = 0.0
            mr = 0.0
            blk = i >> BLOCK_SHIFT
            for b in range(nbuf):
                if dirty[b, blk] == 0:
                    continue
                fx += ftbuf[b, i, 0]
                fy += ftbuf[b, i, 1]
                fz += ftbuf[b, i, 2]
                tx += ftbuf[b, i, 3]
                ty += ftbuf[b, i, 4]
                tz += ftbuf[b, i, 5]
                mr += ftbuf[b, i, 6]
                for d in range(7):
                    ftbuf[b, i, d] = 0.0
            # ---- wall contacts: gather, drop duplicates across mesh edges, then forces
            ri = rad[i]
            ncand = 0
            for kk in range(wstart[i], wstart[i + 1]):
                e = welem[kk]
                w = ewall[e]
                if wstate[w, WALL_ACTIVE] == 0.0:
                    continue
                px, py, pz = to_wall_frame(wstate, w, pos[i, 0], pos[i, 1], pos[i, 2])
                qx, qy, qz, nx, ny, nz, dist, edge = closest_point_called(
                    etype[e], eparam[e], px, py, pz)
                if dist >= ri or ncand >= cand.shape[1]:
                    continue
                if wstate[w, WALL_ROTATED] != 0.0:      # back to the world frame
                    ax = wstate[w, WALL_ANCHOR]
                    ay = wstate[w, WALL_ANCHOR + 1]
                    az = wstate[w, WALL_ANCHOR + 2]
                    qx, qy, qz = rotate_to_world(wstate, w, qx - ax, qy - ay, qz - az)
                    qx, qy, qz = qx + ax, qy + ay, qz + az
                    nx, ny, nz = rotate_to_world(wstate, w, nx, ny, nz)
                qx += wstate[w, WALL_DISP]
                qy += wstate[w, WALL_DISP + 1]
                qz += wstate[w, WALL_DISP + 2]
                ce[ncand, 0] = e
                ce[ncand, 1] = 1 if edge else 0
                ce[ncand, 2] = 1        # kept
                cf[ncand, 0] = qx
                cf[ncand, 1] = qy
                cf[ncand, 2] = qz
                cf[ncand, 3] = nx
                cf[ncand, 4] = ny
                cf[ncand, 5] = nz
                cf[ncand, 6] = dist
                ncand += 1
            for a in range(ncand if ncand > 1 else 0):
                # the same contact seen twice: an edge or rim contact of a wall that also
                # touches this particle with a face, or two contacts of one wall at the same
                # point with the same normal (a shared mesh edge, up to rounding)
                wa = ewall[ce[a, 0]]
                for b in range(ncand):
                    if b == a or ce[b, 2] == 0 or ewall[ce[b, 0]] != wa:
                        continue
                    if ce[a, 1] == 1 and ce[b, 1] == 0:
                        ce[a, 2] = 0
                        break
                    if b < a:
                        same_n = (cf[a, 3] * cf[b, 3] + cf[a, 4] * cf[b, 4]
                                  + cf[a, 5] * cf[b, 5]) > 1.0 - 1e-9
                        gap2 = ((cf[a, 0] - cf[b, 0]) ** 2 + (cf[a, 1] - cf[b, 1]) ** 2
                                + (cf[a, 2] - cf[b, 2]) ** 2)
                        if same_n and (ce[a, 1] == 1 or gap2 < 1e-12 * ri * ri):
                            ce[a, 2] = 0
                            break
            used = 0
            nslot = wnslot[i]
            nslot0 = nslot
            for a in range(ncand):
                if ce[a, 2] == 0:
                    continue
                e = ce[a, 0]
                w = ewall[e]
                s = -1
                for t in range(nslot0):
                    if wslot[i, t] == e:
                        s = t
                if s < 0:               # a new wall contact: claim a slot, zero history
                    if nslot >= MAX_WALL_CONTACTS:
                        continue        # more simultaneous wall contacts than slots
                    s = nslot
                    nslot += 1
                    wslot[i, s] = e
                    for d in range(3):
                        whist[i, s, d] = 0.0
                        if has_hroll:
                            whroll[i, s, d] = 0.0
                used |= 1 << s
                nwall += 1
                qx, qy, qz = cf[a, 0], cf[a, 1], cf[a, 2]
                nx, ny, nz = cf[a, 3], cf[a, 4], cf[a, 5]
                dist = cf[a, 6]
                delta = ri - dist
                pm = mat[i]
                pw = wmat[w]
                # wall velocity at the contact point (translation + rotation about its axis)
                rx = qx - wstate[w, WALL_ANCHOR] - wstate[w, WALL_DISP]
                ry = qy - wstate[w, WALL_ANCHOR + 1] - wstate[w, WALL_DISP + 1]
                rz = qz - wstate[w, WALL_ANCHOR + 2] - wstate[w, WALL_DISP + 2]
                owx = wstate[w, WALL_OMEGA]
                owy = wstate[w, WALL_OMEGA + 1]
                owz = wstate[w, WALL_OMEGA + 2]
                vwx = wstate[w, WALL_VEL] + owy * rz - owz * ry
                vwy = wstate[w, WALL_VEL + 1] + owz * rx - owx * rz
                vwz = wstate[w, WALL_VEL + 2] + owx * ry - owy * rx
                vx = vel[i, 0] - dist * (omg[i, 1] * nz - omg[i, 2] * ny) - vwx
                vy = vel[i, 1] - dist * (omg[i, 2] * nx - omg[i, 0] * nz) - vwy
                vz = vel[i, 2] - dist * (omg[i, 0] * ny - omg[i, 1] * nx) - vwz
                vn = vx * nx + vy * ny + vz * nz
                vtx, vty, vtz = vx - vn * nx, vy - vn * ny, vz - vn * nz
                fn, fn_el, kn = normal_law(delta, vn, ri, mi, table[pm, pw, E_EFF],
                                           table[pm, pw, DAMP_N])
                row = i * kw + s
                ftx, fty, ftz = tangential_law(whist2, row, nx, ny, nz, vtx, vty, vtz, delta, ri,
                                               mi, table[pm, pw, G_EFF], table[pm, pw, DAMP_T],
                                               table[pm, pw, MU], fn, dt)
                tix, tiy, tiz, tjx, tjy, tjz, mri, mrj = rolling_law(
                    whroll2, row, nx, ny, nz, omg[i, 0], omg[i, 1], omg[i, 2], owx, owy, owz,
                    _lever(roff, i, dist, -nx, -ny, -nz), 0.0, dist, 0.0, ri,
                    table[pm, pw, MU_R], table[pm, pw, ETA_R], table[pm, pw, L_R],
                    table[pm, pw, LEVER_KIND], 1.4 * mi * dist * dist, fn_el, kn, dt)
                cfx = fn * nx + ftx
                cfy = fn * ny + fty
                cfz = fn * nz + ftz
                fx += cfx
                fy += cfy
                fz += cfz
                cx = ny * ftz - nz * fty
                cy = nz * ftx - nx * ftz
                cz = nx * fty - ny * ftx
                tx += tix - dist * cx
                ty += tiy - dist * cy
                tz += tiz - dist * cz
                if mri > 0.0:
                    # type A: -mri along the particle's spin; the wall takes the opposite
                    mr += mri
                    wsp = math.sqrt(omg[i, 0] ** 2 + omg[i, 1] ** 2 + omg[i, 2] ** 2)
                    if wsp > 0.0:
                        tix -= mri * omg[i, 0] / wsp
                        tiy -= mri * omg[i, 1] / wsp
                        tiz -= mri * omg[i, 2] / wsp
                # reaction on the wall: force, and torque about the wall's reference point
                wfb[w, 0] -= cfx
                wfb[w, 1] -= cfy
                wfb[w, 2] -= cfz
                wtb[w, 0] -= ry * cfz - rz * cfy + tix
                wtb[w, 1] -= rz * cfx - rx * cfz + tiy
                wtb[w, 2] -= rx * cfy - ry * cfx + tiz
            # contacts that ended lose their slot; the slots in use stay packed at the front
            for t in range(nslot - 1, -1, -1):
                if not (used >> t) & 1:
                    last = nslot - 1
                    if t != last:
                        wslot[i, t] = wslot[i, last]
                        for d in range(3):
                            whist[i, t, d] = whist[i, last, d]
                            if has_hroll:
                                whroll[i, t, d] = whroll[i, last, d]
                    wslot[i, last] = -1
                    nslot -= 1
            wnslot[i] = nslot
            if mode != 2 or not free:
                force[i, 0] = fx
                force[i, 1] = fy
                force[i, 2] = fz
                torque[i, 0] = tx
                torque[i, 1] = ty
                torque[i, 2] = tz
                rollm[i] = mr
            if mode == 0 or not free:
                continue
            # ---- velocity Verlet: final half kick of this step
            im = h / mi
            ii = h / inertia[i]
            vel[i, 0] += fx * im
            vel[i, 1] += fy * im
            vel[i, 2] += fz * im
            omg[i, 0], omg[i, 1], omg[i, 2] = _spin_kick(omg[i, 0], omg[i, 1], omg[i, 2],
                                                         tx, ty, tz, mr, ii)
            if mode == 1:
                continue
            # ---- next step: half kick and drift
            vel[i, 0] += fx * im
            vel[i, 1] += fy * im
            vel[i, 2] += fz * im
            omg[i, 0], omg[i, 1], omg[i, 2] = _spin_kick(omg[i, 0], omg[i, 1], omg[i, 2],
                                                         tx, ty, tz, mr, ii)
            pos[i, 0] += dt * vel[i, 0]
            pos[i, 1] += dt * vel[i, 1]
            pos[i, 2] += dt * vel[i, 2]
            d2 = skin_used2(pos, pos_build, i)
            if d2 > dmax2:
                dmax2 = d2
        counts[c, 1] = nwall
        maxdisp[c] = dmax2


@njit(cache=True, error_model="numpy")
def advance(nsteps, t, dt, forces_valid, gravity, skin, skin_steps, pos, vel, omg, rad, mass,
            inertia, mat, force, torque, rollm, table, start, nbr, hist, hroll, pos_build,
            etype, eparam, ewall, wstate, wmat, wvel_t, wvel_v, wnseg, wremove, waxis, womega,
            wextent,
            wbuild, wstart, welem, wslot, wnslot, whist, whroll, wforce, wtorque, nthreads, need_hroll,
            stats, body, brange, bpos, bvel, bang, bquat, bmass, binert, bforce, btorque, broll, rel,
            roff,
            bd_i, bd_j, bd_par, bd_state, bd_flag, bd_time):
    """Advance nsteps steps of dt seconds from time t; returns the (possibly rebuilt) lists.

    The lists hold the pairs within r_i + r_j + h_i + h_j and the wall elements within r_i +
    2 h_i, h_i a sphere's half skin, set at each build: its speed times skin_steps steps,
    between skin / 2 and two skins (neighbours.set_half_skins; skin_steps = 0: skin / 2 for
    every sphere).  A seed falling fast then takes a wider skin of its own, and the lists last
    longer than if every sphere had to wait for the fastest.  pos_build (N, 4) holds each
    sphere's position at the build and 1 / h_i^2; the lists are rebuilt when some sphere has
    moved its h_i, or a wall so far that it could reach a sphere (the displacement trackers
    give max (d_i / h_i)^2).

    stats (out, float64): [0] pair contacts, [1] wall contacts at the last step,
    [2] list rebuilds during the call.  body ... rel: the clumps (see kernels/bodies.py);
    body (N,) is the clump of each sphere, -1 for a free sphere.  rollm (N,) and broll (nb,):
    the type-A rolling resistance (N m) of each sphere and body at the last evaluation.  bd_*: the parallel bonds
    (see kernels/bonds.py); stats[3] gets the number of bonds broken during the call.
    """
    n = pos.shape[0]
    nw = wstate.shape[0]
    rmax = 0.0
    for i in range(n):
        if rad[i] > rmax:
            rmax = rad[i]
    h0 = 0.5 * skin
    half = np.full(n, h0)
    nbuf = nthreads
    ftbuf = np.zeros((nbuf, n, 8))
    dirty = np.zeros((nbuf, (n >> BLOCK_SHIFT) + 1), np.uint8)
    wfb = np.zeros((nthreads, nw, 3))
    wtb = np.zeros((nthreads, nw, 3))
    counts = np.zeros((nthreads, 2), np.int64)
    maxdisp = np.zeros(nthreads)
    nb = bpos.shape[0]
    bmaxdisp = np.zeros(max(nb, 1))
    # the bodies' state in rows during the call (vector code), back at the end
    bS, bK, bD, bM, bflag = body_soa(bpos, bvel, bang, bquat, bmass, binert, bforce, btorque,
                                     broll, nthreads)
    cand = np.zeros((nthreads, 4 * MAX_WALL_CONTACTS, 3), np.int64)
    cand_f = np.zeros((nthreads, 4 * MAX_WALL_CONTACTS, 7))
    chunks = work_chunks(pos, rad, start, nbr, wstart, nthreads)
    bchunks = body_chunks(brange, chunks)
    cidx = np.empty(nbr.shape[0], np.int32)
    crow = np.empty(nbr.shape[0], np.int32)
    cgeo = np.empty((nbr.shape[0], 4))
    touched = np.ones(nbr.shape[0], np.uint8)
    rebuilds = 0
    nbroken = 0
    has_hroll = need_hroll
    nbond = bd_i.shape[0]

    for step in range(-1 if not forces_valid else 0, nsteps):
        if step >= 0:
            if step == 0:
                kick_drift(pos, vel, omg, mass, inertia, force, torque, rollm, dt, chunks,
                           pos_build, maxdisp, body)
                if nb > 0:
                    body_update(bchunks, 3, dt, gravity, brange, bS, bK, bD, bM, bflag, rel, roff,
                                pos, vel, omg, force, torque, rollm, pos_build, bmaxdisp)
            update_walls(t, dt, wstate, wvel_t, wvel_v, wnseg, wremove, waxis, womega)
            t += dt
        # rho: the largest displacement since the build in half skins.  A pair not listed was
        # h_i + h_j apart at the build; a wall element not listed, 2 h_i (h_i >= h0)
        rho = math.sqrt(max(maxdisp.max(), bmaxdisp.max()))
        wshift = wall_shift(wstate, wbuild, wextent) if nw > 0 else 0.0
        if step < 0 or max(2.0 * rho, rho + wshift / h0) > 2.0:
            if skin_steps > 0.0:
                set_half_skins(vel, skin, skin_steps * dt, half)
            new_start, new_nbr = build_pair_list_skins(pos, rad, half, skin, rmax, body)
            new_hist = np.zeros((new_nbr.shape[0], 3))
            carry_history(start, nbr, hist, new_start, new_nbr, new_hist)
            if has_hroll:
                new_hroll = np.zeros((new_nbr.shape[0], 3))
                carry_history(start, nbr, hroll, new_start, new_nbr, new_hroll)
                hroll = new_hroll
            start, nbr, hist = new_start, new_nbr, new_hist
            wstart, welem = build_wall_list_skins(pos, rad, half, etype, eparam, ewall, wstate)
            for i in range(n):
                for d in range(3):
                    pos_build[i, d] = pos[i, d]
                pos_build[i, 3] = 1.0 / (half[i] * half[i])
            for w in range(nw):
                wbuild[w, 0] = wstate[w, WALL_DISP]
                wbuild[w, 1] = wstate[w, WALL_DISP + 1]
                wbuild[w, 2] = wstate[w, WALL_DISP + 2]
                wbuild[w, 3] = wstate[w, WALL_ANGLE]
            maxdisp[:] = 0.0
            bmaxdisp[:] = 0.0
            chunks = work_chunks(pos, rad, start, nbr, wstart, nthreads)
            bchunks = body_chunks(brange, chunks)
            cidx = np.empty(nbr.shape[0], np.int32)
            crow = np.empty(nbr.shape[0], np.int32)
            cgeo = np.empty((nbr.shape[0], 4))
            touched = np.ones(nbr.shape[0], np.uint8)
            rebuilds += 1
        # the set-up evaluation (step -1) reads the contact history without advancing it
        dt_hist = 0.0 if step < 0 else dt
        pair_forces(pos, vel, omg, rad, mass, mat, start, nbr, hist, hroll, chunks, table,
                    dt_hist, ftbuf, counts, cidx, crow, cgeo, roff, dirty, touched)
        if nbond > 0:
            nbroken += bond_forces(pos, vel, omg, rad, bd_i, bd_j, bd_par, bd_state, bd_flag,
                                   bd_time, dt_hist, t, ftbuf[0])
            dirty[0, :] = 1
        wfb[:, :, :] = 0.0
        wtb[:, :, :] = 0.0
        mode = 0 if step < 0 else (1 if step == nsteps - 1 else 2)
        particle_update(mode, pos, vel, omg, rad, mass, inertia, mat, force, torque, rollm, ftbuf,
                        gravity, dt_hist, wstart, welem, etype, eparam, ewall, wstate, wmat,
                        table, wslot, wnslot, whist, whroll, wfb, wtb, chunks, counts, pos_build,
                        maxdisp, cand, cand_f, body, roff, dirty)
        if nb > 0:
            body_update(bchunks, mode, dt_hist, gravity, brange, bS, bK, bD, bM, bflag, rel,
                        roff, pos, vel, omg, force, torque, rollm, pos_build, bmaxdisp)
        for w in range(nw):
            for d in range(3):
                s1 = 0.0
                s2 = 0.0
                for c in range(nthreads):
                    s1 += wfb[c, w, d]
                    s2 += wtb[c, w, d]
                wforce[w, d] = s1
                wtorque[w, d] = s2
    if nb > 0:
        body_aos(bS, bD, bpos, bvel, bang, bquat, bforce, btorque, broll)
    stats[0] = counts[:, 0].sum()
    stats[1] = counts[:, 1].sum()
    stats[2] = rebuilds
    stats[3] = nbroken
    return t, start, nbr, hist, hroll, wstart, welem
