"""Verlet neighbour lists in O(N): cell binning, half pair list, wall candidate list (njit).

The pair list is a half list in CSR form: row i holds the j > i whose surfaces are within
the skin distance, sorted by j.  The contact history lives beside the list (one row per
pair), and :func:`carry_history` moves it to the rebuilt list.  The list is rebuilt when the
largest displacement since the last build could let two surfaces close the skin.

Bit-reproducibility: rows are built per particle and sorted, so the list does not depend on
the number of threads.
"""

import math

import numpy as np
from numba import njit, prange

from dem.kernels.walls import WALL_ACTIVE, closest_point_called, element_boxes, to_wall_frame

MAX_CELLS = 1 << 22
HALF_SKIN_MAX = 2.0     # the widest half skin a fast sphere takes, in skins


@njit(cache=True, error_model="numpy", parallel=True)
def set_half_skins(vel, skin, horizon, half):
    """Each sphere's half skin for the next lists: the distance it covers at its present
    speed in horizon seconds, between skin / 2 and HALF_SKIN_MAX skins."""
    h0 = 0.5 * skin
    hmax = HALF_SKIN_MAX * skin
    for i in prange(vel.shape[0]):
        h = math.sqrt(vel[i, 0] ** 2 + vel[i, 1] ** 2 + vel[i, 2] ** 2) * horizon
        half[i] = min(max(h, h0), hmax)


@njit(cache=True, error_model="numpy")
def _grid(pos, cell_min):
    """Cell size, origin and dimensions covering all positions (at least cell_min wide)."""
    n = pos.shape[0]
    lo = np.empty(3)
    hi = np.empty(3)
    for d in range(3):
        lo[d] = pos[0, d]
        hi[d] = pos[0, d]
    for i in range(1, n):
        for d in range(3):
            v = pos[i, d]
            if v < lo[d]:
                lo[d] = v
            if v > hi[d]:
                hi[d] = v
    size = cell_min
    while True:
        dims = np.empty(3, np.int64)
        total = 1
        for d in range(3):
            dims[d] = max(1, int((hi[d] - lo[d]) / size) + 1)
            total *= dims[d]
        if total <= MAX_CELLS:
            return size, lo, dims
        size *= 1.5   # particles far apart (one flying off): coarser cells, still O(N) here


@njit(cache=True, error_model="numpy")
def _bin(pos, size, lo, dims):
    """Counting sort of particles into cells: (cell of each particle, cell start, order)."""
    n = pos.shape[0]
    ncell = dims[0] * dims[1] * dims[2]
    cell = np.empty(n, np.int64)
    count = np.zeros(ncell + 1, np.int64)
    for i in range(n):
        cx = min(int((pos[i, 0] - lo[0]) / size), dims[0] - 1)
        cy = min(int((pos[i, 1] - lo[1]) / size), dims[1] - 1)
        cz = min(int((pos[i, 2] - lo[2]) / size), dims[2] - 1)
        c = (cz * dims[1] + cy) * dims[0] + cx
        cell[i] = c
        count[c + 1] += 1
    for c in range(ncell):
        count[c + 1] += count[c]
    fill = count[:-1].copy()
    order = np.empty(n, np.int64)
    for i in range(n):
        c = cell[i]
        order[fill[c]] = i
        fill[c] += 1
    return cell, count, order


TRANSPOSE_PARTS = 4   # parts of the parallel transposition (any number gives the same list)
ROW_CAPACITY = 24   # hits per particle in the one-sweep build (more: sweep again)


@njit(cache=True, error_model="numpy")
def _cell_sorted(pos, rad, half, body, cell, order):
    """Positions, radii, half skins, clumps and cells in cell order (structure of arrays):
    the sweep then reads each cell's particles from consecutive memory."""
    n = order.shape[0]
    xs = np.empty(n)
    ys = np.empty(n)
    zs = np.empty(n)
    rs = np.empty(n)
    hs = np.empty(n)
    bs = np.empty(n, np.int64)
    cs = np.empty(n, np.int64)
    for m in range(n):
        j = order[m]
        xs[m] = pos[j, 0]
        ys[m] = pos[j, 1]
        zs[m] = pos[j, 2]
        rs[m] = rad[j]
        hs[m] = half[j]
        bs[m] = body[j]
        cs[m] = cell[j]
    return xs, ys, zs, rs, hs, bs, cs


@njit(cache=True, error_model="numpy", parallel=True)
def _scan_half(xs, ys, zs, rs, hs, bs, skin, size, rmax, hmax, dims, cell_of, cstart, hits,
               nhit):
    """Every pair within r_i + r_j + h_i + h_j found once (h: each sphere's half skin, hs in
    cell order; skin = 2 h0, h0 the smallest half skin, which most spheres have), in cell
    order m (the particles of cell c are m = cstart[c] .. cstart[c + 1] - 1).

    A sphere of half skin h0 looks at the particles after it in its own cell and at all
    those of the 13 cells that follow its cell in (z, y, x) order (half of the 27-cell
    stencil; the other half finds m from the other side), and pairs with those of half skin
    h0 only: r_m + r_q + skin.  Cells next to each other along x are consecutive in that
    order, so the 14 cells are 5 runs of consecutive particles: the rest of the own cell and
    the cell at x + 1, and the rows (y + 1, z), (y - 1, z + 1), (y, z + 1), (y + 1, z + 1)
    from x - 1 to x + 1.  A sphere of a wider skin (a fast one) reaches past the
    neighbouring cells: it looks at every cell within its reach (size: the cell size; rmax,
    hmax: the largest radius and half skin), pairs with every sphere of half skin h0 and
    with those of wider skins after it.  So each pair is found once.  The q found (cell
    order) go to hits[m, :] as long as they fit; nhit[m] is the true number.  Members of
    one clump (bs[m] == bs[q] >= 0) are never paired.

    hits has one spare column: every sphere tried is written at hits[m, min(k, cap)] and k
    counts the hits, so the loop has no branch on the test (a hit among the spheres tried is
    rare and unpredictable) and the spare column takes the writes past the capacity.  The
    runs are indexed with unsigned integers: with signed ones Numba adds the length to a
    negative index, and LLVM then reads xs[q] as if q could be anywhere (no consecutive
    loads; the measured sweep took half as long again)."""
    n = xs.shape[0]
    cap = hits.shape[1] - 1
    h0 = 0.5 * skin
    no_fast = hmax <= h0    # then the sweep need not read hs for every sphere it tries
    nx, ny, nz = dims[0], dims[1], dims[2]
    for m in prange(n):
        c = cell_of[m]
        cx = c % nx
        cy = (c // nx) % ny
        cz = c // (nx * ny)
        xi, yi, zi, ri, hi = xs[m], ys[m], zs[m], rs[m], hs[m]
        bi = bs[m]
        k = 0
        if hi > h0:
            um = np.uint64(m)
            w = int(math.ceil((ri + rmax + hi + hmax) / size))
            x0 = max(cx - w, 0)
            x1 = min(cx + w, nx - 1)
            for z in range(max(cz - w, 0), min(cz + w + 1, nz)):
                for y in range(max(cy - w, 0), min(cy + w + 1, ny)):
                    row = (z * ny + y) * nx
                    for q in range(np.uint64(cstart[row + x0]), np.uint64(cstart[row + x1 + 1])):
                        ex = xs[q] - xi
                        ey = ys[q] - yi
                        ez = zs[q] - zi
                        cut = ri + rs[q] + hi + hs[q]
                        hits[m, np.uint64(min(k, cap))] = q
                        k += ((ex * ex + ey * ey + ez * ez < cut * cut)
                              & ((bi < 0) | (bs[q] != bi)) & ((hs[q] <= h0) | (q > um)))
            nhit[m] = k
            continue
        x0 = cx - 1 if cx > 0 else 0
        x1 = cx + 1 if cx + 1 < nx else nx - 1
        for r in range(5):
            if r == 0:
                a = m + 1
                b = cstart[(cz * ny + cy) * nx + x1 + 1]
            else:
                y = cy + 1 if r == 1 or r == 4 else (cy - 1 if r == 2 else cy)
                z = cz if r == 1 else cz + 1
                if y < 0 or y >= ny or z >= nz:
                    continue
                row = (z * ny + y) * nx
                a = cstart[row + x0]
                b = cstart[row + x1 + 1]
            for q in range(np.uint64(a), np.uint64(b)):
                ex = xs[q] - xi
                ey = ys[q] - yi
                ez = zs[q] - zi
                cut = ri + rs[q] + skin
                hits[m, np.uint64(min(k, cap))] = q
                k += ((ex * ex + ey * ey + ez * ez < cut * cut) & ((bi < 0) | (bs[q] != bi))
                      & (no_fast or hs[q] <= h0))
        nhit[m] = k


@njit(cache=True, error_model="numpy", parallel=True)
def _to_rows(order, hits, nhit, slot, nbr, fill_pass):
    """The pairs of the sweep (cell order) to row a = min(i, j) of the original indices, in
    parallel without write conflicts: part t of the sweep counts its pairs per row into
    slot[t, a] (count pass), then writes them to its own slots of each row, from slot[t, a]
    on (fill pass, slot = the offsets)."""
    nt = slot.shape[0]
    n = order.shape[0]
    for t in prange(nt):
        # unsigned indices: no wrap-around of negative ones (see _scan_half)
        for m in range(np.uint64(t * n // nt), np.uint64((t + 1) * n // nt)):
            i = np.uint64(order[m])
            for k in range(np.uint64(nhit[m])):
                j = np.uint64(order[np.uint64(hits[m, k])])
                a = min(i, j)
                if fill_pass:
                    nbr[np.uint64(slot[t, a])] = max(i, j)
                slot[t, a] += 1


@njit(cache=True, error_model="numpy", parallel=True)
def _sort_rows(start, nbr):
    """Insertion sort of every CSR row: a deterministic order, independent of cell layout."""
    for i in prange(start.shape[0] - 1):
        a = start[i]
        for p in range(a + 1, start[i + 1]):
            v = nbr[p]
            q = p - 1
            while q >= a and nbr[q] > v:
                nbr[q + 1] = nbr[q]
                q -= 1
            nbr[q + 1] = v


@njit(cache=True, error_model="numpy")
def build_pair_list(pos, rad, skin, rmax, body):
    """Half neighbour list (start (N+1,), nbr (M,)) of pairs closer than r_i + r_j + skin;
    body (N,) int64: the clump of each sphere (-1 free), members of one clump not paired.
    Row i holds the j > i, sorted.  The lists do not depend on the thread count (rows
    sorted).  :func:`build_pair_list_skins` with every half skin skin / 2."""
    return build_pair_list_skins(pos, rad, np.full(pos.shape[0], 0.5 * skin), skin, rmax, body)


@njit(cache=True, error_model="numpy")
def build_pair_list_skins(pos, rad, half, skin, rmax, body):
    """Half neighbour list (start (N+1,), nbr (M,)) of pairs closer than r_i + r_j + h_i +
    h_j, h = half (N,) each sphere's half skin, at least skin / 2; body (N,) int64: the
    clump of each sphere (-1 free), members of one clump not paired.  Row i holds the j > i,
    sorted.  The cell sweep finds each pair once, reading the particles in cell order
    (:func:`_scan_half`: cells of 2 rmax + skin), then the pairs go to the row of their
    lower index in parallel (:func:`_to_rows`).  The lists do not depend on the thread
    count (rows sorted)."""
    n = pos.shape[0]
    start = np.zeros(n + 1, np.int64)
    if n == 0:
        return start, np.empty(0, np.int64)
    size, lo, dims = _grid(pos, 2.0 * rmax + skin)
    cell, cstart, order = _bin(pos, size, lo, dims)
    xs, ys, zs, rs, hs, bs, cell_of = _cell_sorted(pos, rad, half, body, cell, order)
    hmax = half.max()
    nhit = np.empty(n, np.int64)
    cap = ROW_CAPACITY
    while True:
        hits = np.empty((n, cap + 1), np.int64)
        _scan_half(xs, ys, zs, rs, hs, bs, skin, size, rmax, hmax, dims, cell_of, cstart, hits,
                   nhit)
        need = nhit.max()
        if need <= cap:
            break
        cap = need      # a crowded cell (polydisperse or compressed): sweep again, wider
    nt = min(TRANSPOSE_PARTS, n)
    cnt = np.zeros((nt, n), np.int64)
    _to_rows(order, hits, nhit, cnt, np.empty(0, np.int64), False)
    off = np.empty((nt, n), np.int64)
    total = 0
    for a in range(n):
        start[a] = total
        for t in range(nt):
            off[t, a] = total
            total += cnt[t, a]
    start[n] = total
    nbr = np.empty(total, np.int64)
    _to_rows(order, hits, nhit, off, nbr, True)
    _sort_rows(start, nbr)
    return start, nbr


@njit(cache=True, error_model="numpy", parallel=True)
def carry_history(old_start, old_nbr, old_hist, new_start, new_nbr, new_hist):
    """Copy each pair's history row from the old list to the new one (both rows sorted by j).

    Pairs new to the list start from zero history; pairs that left it lose theirs (they were
    out of contact anyway, their history was already zero).
    """
    n = new_start.shape[0] - 1
    width = new_hist.shape[1]
    for i in prange(n):
        # unsigned indices: no wrap-around of negative ones (see _scan_half)
        a = np.uint64(old_start[i])
        b = np.uint64(old_start[i + 1]) if i + 1 < old_start.shape[0] else a
        for k in range(np.uint64(new_start[i]), np.uint64(new_start[i + 1])):
            j = new_nbr[k]
            while a < b and old_nbr[a] < j:
                a += np.uint64(1)
            if a < b and old_nbr[a] == j:
                for d in range(width):
                    new_hist[k, d] = old_hist[a, d]
            else:
                for d in range(width):
                    new_hist[k, d] = 0.0


@njit(cache=True, error_model="numpy")
def balanced_chunks(start, nchunks):
    """Row boundaries (nchunks + 1,) splitting a CSR list into chunks of about equal pairs."""
    n = start.shape[0] - 1
    b = np.empty(nchunks + 1, np.int64)
    b[0] = 0
    total = start[n]
    row = 0
    for c in range(1, nchunks):
        target = (total * c) // nchunks
        while row < n and start[row] < target:
            row += 1
        b[c] = row
    b[nchunks] = n
    return b


WALL_ROW_CAPACITY = 16   # wall candidates per particle in the one-pass build (more: again)


@njit(cache=True, error_model="numpy", parallel=True)
def _scan_walls(pos, rad, half, etype, eparam, ewall, wstate, box, hits, nhit):
    """Per particle, the elements of active walls within radius + 2 h (h = half[i], its half
    skin): the first hits.shape[1] of them to hits[i, :], their true number to nhit[i]."""
    n = pos.shape[0]
    ne = etype.shape[0]
    cap = hits.shape[1]
    for i in prange(n):
        k = 0
        cut = rad[i] + 2.0 * half[i]
        for e in range(ne):
            w = ewall[e]
            if wstate[w, WALL_ACTIVE] == 0.0:
                continue
            px, py, pz = to_wall_frame(wstate, w, pos[i, 0], pos[i, 1], pos[i, 2])
            if (px < box[e, 0] - cut or px > box[e, 3] + cut or py < box[e, 1] - cut
                    or py > box[e, 4] + cut or pz < box[e, 2] - cut or pz > box[e, 5] + cut):
                continue
            r = closest_point_called(etype[e], eparam[e], px, py, pz)
            if r[6] < cut:
                if k < cap:
                    hits[i, k] = e
                k += 1
        nhit[i] = k


@njit(cache=True, error_model="numpy")
def build_wall_list(pos, rad, skin, etype, eparam, ewall, wstate):
    """Per particle (CSR), the wall elements of active walls within radius + skin, in
    element order: :func:`build_wall_list_skins` with every half skin skin / 2."""
    return build_wall_list_skins(pos, rad, np.full(pos.shape[0], 0.5 * skin), etype, eparam,
                                 ewall, wstate)


@njit(cache=True, error_model="numpy")
def build_wall_list_skins(pos, rad, half, etype, eparam, ewall, wstate):
    """Per particle (CSR), the wall elements of active walls within radius + 2 h, h = half
    (N,) its half skin, in element order.  One sweep into rows of a fixed capacity
    (min(elements, 16)), again wider if a particle has more candidates (the geometry tests
    are the cost)."""
    n = pos.shape[0]
    start = np.zeros(n + 1, np.int64)
    box = element_boxes(etype, eparam)
    cap = max(1, min(etype.shape[0], WALL_ROW_CAPACITY))
    nhit = np.zeros(n, np.int64)
    while True:
        hits = np.empty((n, cap), np.int64)
        _scan_walls(pos, rad, half, etype, eparam, ewall, wstate, box, hits, nhit)
        need = nhit.max() if n > 0 else 0
        if need <= cap:
            break
        cap = need
    for i in range(n):
        start[i + 1] = start[i] + nhit[i]
    elems = np.empty(start[n], np.int64)
    for i in range(n):
        a = start[i]
        for k in range(nhit[i]):
            elems[a + k] = hits[i, k]
    return start, elems


@njit(cache=True, error_model="numpy", parallel=True)
def _row_work(pos, rad, start, nbr, wstart, w):
    """w[i]: the work of particle i's row for :func:`work_chunks`."""
    n = start.shape[0] - 1
    nwl = wstart.shape[0] - 1
    for i in prange(n):
        wi = start[i + 1] - start[i] + 1
        if i < nwl:
            wi += 4 * (wstart[i + 1] - wstart[i])
        # unsigned indices: no wrap-around of negative ones (see _scan_half)
        for k in range(np.uint64(start[i]), np.uint64(start[i + 1])):
            j = np.uint64(nbr[k])
            d2 = ((pos[i, 0] - pos[j, 0]) ** 2 + (pos[i, 1] - pos[j, 1]) ** 2
                  + (pos[i, 2] - pos[j, 2]) ** 2)
            if d2 < (rad[i] + rad[j]) ** 2:
                wi += 3
        w[i] = wi


@njit(cache=True, error_model="numpy")
def work_chunks(pos, rad, start, nbr, wstart, nchunks):
    """Particle boundaries giving each thread about the same work, one partition for the
    pair loop, the per-particle pass and the clump update, so that each thread reads the
    loads and positions that it wrote itself (in its own core's cache): a list entry costs
    1, a touching pair 3 more (the dense bottom of a bed would otherwise load one thread), a
    particle 1 and a wall candidate 4."""
    n = start.shape[0] - 1
    w = np.empty(n, np.int64)
    _row_work(pos, rad, start, nbr, wstart, w)
    cum = np.empty(n + 1, np.int64)
    cum[0] = 0
    for i in range(n):
        cum[i + 1] = cum[i] + w[i]
    return balanced_chunks(cum, nchunks)
