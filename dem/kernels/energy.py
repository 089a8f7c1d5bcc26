"""Energies of the particle system (njit): kinetic, and elastic energy stored in contacts."""
import math

import numpy as np
from numba import njit

from dem.kernels.walls import WALL_ACTIVE, closest_point, to_wall_frame


@njit(cache=True, error_model="numpy")
def kinetic_energy(vel, omg, mass, inertia):
    """(translational, rotational) kinetic energy, J."""
    et = 0.0
    er = 0.0
    for i in range(vel.shape[0]):
        et += 0.5 * mass[i] * (vel[i, 0] ** 2 + vel[i, 1] ** 2 + vel[i, 2] ** 2)
        er += 0.5 * inertia[i] * (omg[i, 0] ** 2 + omg[i, 1] ** 2 + omg[i, 2] ** 2)
    return et, er


@njit(cache=True, error_model="numpy")
def hertz_elastic_energy(pos, rad, mat, start, nbr, hist, table, etype, eparam, ewall, wstate,
                         wmat, wstart, welem, wslot, whist):
    """Elastic energy in contacts, J: Hertz normal (8/15) E* sqrt(R*) delta^(5/2) plus the
    tangential spring 1/2 k_t |xi|^2, over pairs and wall contacts."""
    u = 0.0
    n = pos.shape[0]
    for i in range(n):
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            d = math.sqrt((pos[i, 0] - pos[j, 0]) ** 2 + (pos[i, 1] - pos[j, 1]) ** 2
                          + (pos[i, 2] - pos[j, 2]) ** 2)
            delta = rad[i] + rad[j] - d
            if delta <= 0.0:
                continue
            r_eff = rad[i] * rad[j] / (rad[i] + rad[j])
            p = table[mat[i], mat[j]]
            u += 8.0 / 15.0 * p[0] * math.sqrt(r_eff) * delta ** 2.5
            kt = 8.0 * p[1] * math.sqrt(r_eff * delta)
            u += 0.5 * kt * (hist[k, 0] ** 2 + hist[k, 1] ** 2 + hist[k, 2] ** 2)
        for kk in range(wstart[i], wstart[i + 1]):
            e = welem[kk]
            w = ewall[e]
            if wstate[w, WALL_ACTIVE] == 0.0:
                continue
            px, py, pz = to_wall_frame(wstate, w, pos[i, 0], pos[i, 1], pos[i, 2])
            r = closest_point(etype[e], eparam[e], px, py, pz)
            delta = rad[i] - r[6]
            if delta <= 0.0:
                continue
            p = table[mat[i], wmat[w]]
            u += 8.0 / 15.0 * p[0] * math.sqrt(rad[i]) * delta ** 2.5
            for s in range(wslot.shape[1]):
                if wslot[i, s] == e:
                    kt = 8.0 * p[1] * math.sqrt(rad[i] * delta)
                    u += 0.5 * kt * (whist[i, s, 0] ** 2 + whist[i, s, 1] ** 2 + whist[i, s, 2] ** 2)
    return u


@njit(cache=True, error_model="numpy")
def contacts_per_particle(pos, rad, start, nbr):
    """Number of particle-particle contacts of each particle (walls not counted)."""
    n = pos.shape[0]
    cnt = np.zeros(n, np.int64)
    for i in range(n):
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            d2 = ((pos[i, 0] - pos[j, 0]) ** 2 + (pos[i, 1] - pos[j, 1]) ** 2
                  + (pos[i, 2] - pos[j, 2]) ** 2)
            if d2 < (rad[i] + rad[j]) ** 2:
                cnt[i] += 1
                cnt[j] += 1
    return cnt
