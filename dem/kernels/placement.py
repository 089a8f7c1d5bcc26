"""Random sequential placement of non-overlapping spheres in a region (njit)."""
import math

import numpy as np
from numba import njit

BOX = 0
CYLINDER = 1


@njit(cache=True, error_model="numpy")
def _in_region(kind, g, r, x, y, z):
    if kind == BOX:
        return (g[0] + r <= x <= g[3] - r and g[1] + r <= y <= g[4] - r
                and g[2] + r <= z <= g[5] - r)
    # cylinder: centre (g0, g1), radius g2, z from g3 to g4
    return (math.hypot(x - g[0], y - g[1]) <= g[2] - r and g[3] + r <= z <= g[4] - r)


@njit(cache=True, error_model="numpy")
def random_sequential(kind, g, lo, hi, radii, gap, seed, max_attempts):
    """Place spheres one by one at uniform random points of the region, rejecting overlaps
    (surface gap >= gap); returns (positions (N, 3), number placed)."""
    np.random.seed(seed)
    n = radii.shape[0]
    pos = np.zeros((n, 3))
    rmax = radii.max()
    cs = 2.0 * rmax + gap
    dims = np.empty(3, np.int64)
    for d in range(3):
        dims[d] = max(1, int((hi[d] - lo[d]) / cs) + 1)
    head = np.full(dims[0] * dims[1] * dims[2], -1, np.int64)
    nxt = np.full(n, -1, np.int64)
    placed = 0
    for k in range(n):
        r = radii[k]
        ok = False
        for attempt in range(max_attempts):
            x = lo[0] + r + (hi[0] - lo[0] - 2 * r) * np.random.random()
            y = lo[1] + r + (hi[1] - lo[1] - 2 * r) * np.random.random()
            z = lo[2] + r + (hi[2] - lo[2] - 2 * r) * np.random.random()
            if not _in_region(kind, g, r, x, y, z):
                continue
            cx = min(int((x - lo[0]) / cs), dims[0] - 1)
            cy = min(int((y - lo[1]) / cs), dims[1] - 1)
            cz = min(int((z - lo[2]) / cs), dims[2] - 1)
            clear = True
            for ix in range(max(cx - 1, 0), min(cx + 2, dims[0])):
                for iy in range(max(cy - 1, 0), min(cy + 2, dims[1])):
                    for iz in range(max(cz - 1, 0), min(cz + 2, dims[2])):
                        j = head[(iz * dims[1] + iy) * dims[0] + ix]
                        while j >= 0:
                            dmin = r + radii[j] + gap
                            if ((pos[j, 0] - x) ** 2 + (pos[j, 1] - y) ** 2
                                    + (pos[j, 2] - z) ** 2) < dmin * dmin:
                                clear = False
                                break
                            j = nxt[j]
                        if not clear:
                            break
                    if not clear:
                        break
                if not clear:
                    break
            if clear:
                pos[k, 0] = x
                pos[k, 1] = y
                pos[k, 2] = z
                c = (cz * dims[1] + cy) * dims[0] + cx
                nxt[k] = head[c]
                head[c] = k
                ok = True
                break
        if not ok:
            return pos, placed
        placed += 1
    return pos, placed
