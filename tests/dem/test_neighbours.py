"""Verlet lists against O(N^2) references; history carried across rebuilds; the skin and
the spheres' own skins (skin_steps) are bookkeeping parameters that do not change the
trajectory."""
import numpy as np
import pytest

import dem
from dem.kernels import walls as kw
from dem.kernels.neighbours import (balanced_chunks, build_pair_list, build_pair_list_skins,
                                    build_wall_list, build_wall_list_skins, carry_history,
                                    work_chunks)
from dem.simulation import SKIN_STEPS


def _free(n):
    """No clumps: every sphere free."""
    return np.full(n, -1, np.int64)


def reference_pairs(pos, rad, skin):
    """All i < j with |x_i - x_j| < r_i + r_j + skin, by brute force."""
    d = np.linalg.norm(pos[:, None] - pos[None], axis=2)
    cut = rad[:, None] + rad[None] + skin
    i, j = np.nonzero(np.triu(d < cut, k=1))
    return set(zip(i.tolist(), j.tolist()))


def csr_pairs(start, nbr):
    out = set()
    for i in range(len(start) - 1):
        row = nbr[start[i]:start[i + 1]]
        assert np.all(np.diff(row) > 0), f"row {i} not strictly sorted: {row}"
        assert np.all(row > i), f"row {i} holds j <= i (not a half list)"
        out |= {(i, int(j)) for j in row}
    return out


def random_spheres(n, seed, box=0.02):
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0, box, size=(n, 3))
    rad = rng.uniform(0.4e-3, 1.6e-3, size=n)     # polydisperse, 4:1
    return pos, rad


@pytest.mark.parametrize("outlier", [None, (1e3, -2e3, 5e2)], ids=["compact", "outlier"])
@pytest.mark.parametrize("skin", [1e-4, 7e-4])
def test_pair_list_matches_brute_force(outlier, skin):
    pos, rad = random_spheres(400, seed=3)
    if outlier is not None:         # one particle flown far away: coarser cells, same list
        pos[17] = outlier
    start, nbr = build_pair_list(pos, rad, skin, rad.max(), _free(len(pos)))
    assert start.shape == (len(pos) + 1,) and start[0] == 0 and start[-1] == len(nbr)
    got = csr_pairs(start, nbr)
    want = reference_pairs(pos, rad, skin)
    assert len(want) > 200               # the test has pairs to find
    assert got == want
    if outlier is not None:
        assert not any(17 in p for p in got)


def test_pair_list_clustered_outlier_and_edge_cases():
    # two particles only, within the cut-off; a row per particle even if empty
    pos = np.array([[0.0, 0.0, 0.0], [0.0021, 0.0, 0.0], [5.0, 5.0, 5.0]])
    rad = np.array([1e-3, 1e-3, 1e-3])
    start, nbr = build_pair_list(pos, rad, 2e-4, 1e-3, _free(len(pos)))
    assert csr_pairs(start, nbr) == {(0, 1)}
    start, nbr = build_pair_list(pos, rad, 5e-5, 1e-3, _free(len(pos)))   # 2.1 mm > 2 mm + 0.05 mm
    assert csr_pairs(start, nbr) == set()
    start, nbr = build_pair_list(np.zeros((0, 3)), np.zeros(0), 1e-4, 1e-3, _free(0))
    assert start.tolist() == [0] and nbr.size == 0


def test_crowded_cells_clumps_and_threads_give_the_brute_force_list():
    """A cluster denser than the sweep's first row capacity (it sweeps again, wider), clump
    members never paired with each other, and the same list on 1 and 2 threads."""
    import numba
    rng = np.random.default_rng(11)
    pos, rad = random_spheres(300, seed=5)
    pos[:80] = 0.01 + rng.uniform(-5e-4, 5e-4, size=(80, 3))   # 80 spheres within 1 mm
    body = np.full(len(pos), -1, np.int64)
    for b, first in enumerate(range(100, 220, 4)):               # clumps of 4 adjacent indices
        body[first:first + 4] = b
        pos[first + 1:first + 4] = pos[first] + rng.uniform(-1e-3, 1e-3, size=(3, 3))
    skin = 5e-4
    want = {(i, j) for i, j in reference_pairs(pos, rad, skin)
            if body[i] < 0 or body[i] != body[j]}
    lists = []
    old = numba.get_num_threads()
    try:
        for threads in (1, min(2, numba.config.NUMBA_NUM_THREADS)):
            numba.set_num_threads(threads)
            lists.append(build_pair_list(pos, rad, skin, rad.max(), body))
    finally:
        numba.set_num_threads(old)
    got = csr_pairs(*lists[0])
    assert got == want
    assert max(sum(1 for p in got if p[0] == i) for i in range(80)) > 24   # past the capacity
    assert any(body[i] >= 0 and body[j] >= 0 for i, j in got)              # clumps do meet
    for a, b in zip(lists[0], lists[1]):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("threads", [1, 2])
def test_per_sphere_skins_give_the_brute_force_list(threads):
    """Spheres with their own half skins h (fast ones wider than skin / 2, reaching past the
    neighbouring cells): every pair within r_i + r_j + h_i + h_j, once, clump members never
    paired, on either thread count; the wall list within r_i + 2 h_i."""
    import numba
    rng = np.random.default_rng(21)
    pos, rad = random_spheres(500, seed=13)
    skin = 4e-4
    half = np.full(len(pos), 0.5 * skin)
    fast = rng.choice(len(pos), 60, replace=False)
    half[fast] = rng.uniform(0.5 * skin, skin, size=60)
    half[fast[:10]] = 2.0 * skin                 # the widest: both of a pair may be fast
    body = np.full(len(pos), -1, np.int64)
    for b, first in enumerate(range(200, 320, 3)):
        body[first:first + 3] = b
        pos[first + 1:first + 3] = pos[first] + rng.uniform(-1e-3, 1e-3, size=(2, 3))
    d = np.linalg.norm(pos[:, None] - pos[None], axis=2)
    near = np.triu(d < rad[:, None] + rad[None] + half[:, None] + half[None], k=1)
    want = {(int(i), int(j)) for i, j in zip(*np.nonzero(near))
            if body[i] < 0 or body[i] != body[j]}
    old = numba.get_num_threads()
    try:
        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
        start, nbr = build_pair_list_skins(pos, rad, half, skin, rad.max(), body)
    finally:
        numba.set_num_threads(old)
    got = csr_pairs(start, nbr)
    assert got == want and len(nbr) == len(want)      # each pair once
    fast_set = set(fast.tolist())
    assert sum(1 for i, j in got if i in fast_set and j in fast_set) > 0
    wider = {p for p in got if d[p] > rad[p[0]] + rad[p[1]] + skin}
    assert len(wider) > 20                  # pairs only a fast sphere's skin reaches
    assert got >= csr_pairs(*build_pair_list(pos, rad, skin, rad.max(), body))

    floor = dem.Plane(point=(0, 0, 0.001), normal=(0, 0, 1))
    etype, eparam, ewall, wstate = _wall_table([floor])
    ws, we = build_wall_list_skins(pos, rad, half, etype, eparam, ewall, wstate)
    listed = np.flatnonzero(np.diff(ws) > 0)
    np.testing.assert_array_equal(listed, np.flatnonzero(pos[:, 2] - 0.001 < rad + 2 * half))


def test_carry_history_keeps_surviving_pairs_and_zeros_new_ones():
    pos, rad = random_spheres(150, seed=8, box=0.015)
    skin = 3e-4
    s0, n0 = build_pair_list(pos, rad, skin, rad.max(), _free(len(pos)))
    # identifiable history: row k of pair (i, j) holds (i, j, 1)
    rows0 = np.repeat(np.arange(len(pos)), np.diff(s0))
    h0 = np.column_stack([rows0, n0, np.ones(len(n0))]).astype(float)
    rng = np.random.default_rng(9)
    pos1 = pos + rng.normal(0, 3e-4, size=pos.shape)
    s1, n1 = build_pair_list(pos1, rad, skin, rad.max(), _free(len(pos1)))
    h1 = np.full((len(n1), 3), np.nan)
    carry_history(s0, n0, h0, s1, n1, h1)
    old = csr_pairs(s0, n0)
    rows1 = np.repeat(np.arange(len(pos)), np.diff(s1))
    kept = new = 0
    for k, (i, j) in enumerate(zip(rows1, n1)):
        if (i, int(j)) in old:
            np.testing.assert_array_equal(h1[k], [i, j, 1.0])
            kept += 1
        else:
            np.testing.assert_array_equal(h1[k], 0.0)
            new += 1
    assert kept > 50 and new > 5       # both cases exercised


def test_work_chunks_weigh_each_row_as_documented_on_any_thread_count():
    """The threads' split: a list entry 1, a touching pair 3 more, a particle 1, a wall
    candidate 4, summed by rows (by hand here) and cut into equal parts; the same split
    whatever the number of threads that computes it."""
    import numba
    pos, rad = random_spheres(300, seed=12, box=0.012)
    start, nbr = build_pair_list(pos, rad, 4e-4, rad.max(), _free(len(pos)))
    wstart = np.concatenate([[0], np.cumsum(np.arange(len(pos)) % 3)])   # 0-2 candidates
    w = np.diff(start) + 1 + 4 * np.diff(wstart)
    rows = np.repeat(np.arange(len(pos)), np.diff(start))
    touching = (np.linalg.norm(pos[rows] - pos[nbr], axis=1) < rad[rows] + rad[nbr])
    assert 50 < touching.sum() < len(nbr)          # both kinds of entries
    np.add.at(w, rows[touching], 3)
    cum = np.concatenate([[0], np.cumsum(w)])
    old = numba.get_num_threads()
    try:
        for threads in (1, min(2, numba.config.NUMBA_NUM_THREADS)):
            numba.set_num_threads(threads)
            for parts in (1, 2, 3, 7):
                np.testing.assert_array_equal(work_chunks(pos, rad, start, nbr, wstart, parts),
                                              balanced_chunks(cum, parts))
    finally:
        numba.set_num_threads(old)


def _wall_table(geoms):
    types, params, owner = [], [], []
    for w, g in enumerate(geoms):
        for t, p in g.elements():
            types.append(t)
            params.append(p)
            owner.append(w)
    wstate = np.zeros((len(geoms), kw.WALL_STATE_WIDTH))
    wstate[:, kw.WALL_ROT:kw.WALL_ROT + 9] = np.eye(3).ravel()
    wstate[:, kw.WALL_ACTIVE] = 1.0
    return (np.asarray(types, np.int64), np.asarray(params), np.asarray(owner, np.int64), wstate)


def test_wall_list_matches_brute_force_distances():
    floor = dem.Plane(point=(0, 0, 0.001), normal=(0, 0, 1))
    side = dem.Rectangle(center=(0.01, 0.01, 0.01), normal=(1, 0, 0), u=(0, 1, 0),
                         length_u=0.008, length_v=0.012)
    tube = dem.Cylinder(radius=0.006, height=0.015, base=(0.01, 0.01, 0.0), axis=(0, 0, 1))
    gone = dem.Plane(point=(0, 0, 0.019), normal=(0, 0, -1))
    etype, eparam, ewall, wstate = _wall_table([floor, side, tube, gone])
    wstate[3, kw.WALL_ACTIVE] = 0.0           # an inactive (removed) wall: never listed
    wstate[0, kw.WALL_DISP:kw.WALL_DISP + 3] = (0.0, 0.0, 0.0005)   # the floor moved up 0.5 mm
    pos, rad = random_spheres(500, seed=5)
    skin = 5e-4
    start, elems = build_wall_list(pos, rad, skin, etype, eparam, ewall, wstate)
    # distances by hand: plane (signed, moved), rectangle (clamped in-plane), tube |rho - R|
    d = np.empty((len(pos), 3))
    d[:, 0] = pos[:, 2] - 0.0015
    r = pos - side.center
    a = np.clip(r @ side.u, -0.004, 0.004)
    b = np.clip(r @ side.v, -0.006, 0.006)
    d[:, 1] = np.linalg.norm(r - a[:, None] * side.u - b[:, None] * side.v, axis=1)
    rho = np.hypot(pos[:, 0] - 0.01, pos[:, 1] - 0.01)
    dz = np.clip(pos[:, 2], 0.0, 0.015) - pos[:, 2]
    d[:, 2] = np.hypot(rho - 0.006, dz)
    want = [set(np.flatnonzero(d[i] < rad[i] + skin).tolist()) for i in range(len(pos))]
    got = [set(elems[start[i]:start[i + 1]].tolist()) for i in range(len(pos))]
    assert got == want
    assert sum(len(s) for s in want) > 100
    assert all(3 not in s for s in got)


def _pour(skin, nsteps=400, skin_steps=0.0):
    sim = dem.Simulation(gravity=(0.0, 0.0, -9.81), skin=skin, threads=1, skin_steps=skin_steps)
    m = sim.add_material("soft", density=1000.0, shear_modulus=1e6, poisson=0.3)
    sim.set_interaction(m, m, restitution=0.3, friction=0.5)
    sim.add_wall(dem.Plane(point=(0, 0, 0), normal=(0, 0, 1)), m)
    sim.add_wall(dem.Cylinder(radius=0.008, height=0.04), m)
    rad = dem.factory.normal_radii(40, 1.2e-3, 0.15e-3, seed=2)
    pos = dem.factory.random_in_cylinder(40, rad, (0, 0), 0.008, 0.0, 0.03, seed=4)
    rng = np.random.default_rng(1)
    sim.add_spheres(m, pos, rad, velocities=rng.normal(0, 0.2, size=(40, 3)))
    sim.set_time_step(0.2)
    sim.initial = pos
    contacts = []
    sim.add_recorder(20 * sim.time_step, lambda s: contacts.append(s.n_pair_contacts + s.n_wall_contacts))
    sim.run_steps(nsteps)
    sim.contacts_seen = contacts
    return sim


def test_skin_does_not_change_the_trajectory():
    a = _pour(skin=1e-4)
    b = _pour(skin=1.2e-3)
    # the lists are rebuilt at different times, but every touching pair is in both
    assert a.stats.rebuilds > b.stats.rebuilds
    assert max(a.contacts_seen) > 0 and a.contacts_seen == b.contacts_seen
    scale = np.abs(a.positions).max()
    np.testing.assert_allclose(b.positions, a.positions, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(b.velocities, a.velocities, rtol=0,
                               atol=1e-12 * np.abs(a.velocities).max())
    # and the particles did move in those steps (the comparison is not of a still state)
    assert np.linalg.norm(a.positions - a.initial, axis=1).max() > 5e-4


def test_per_sphere_skins_keep_the_trajectory_bit_for_bit_with_fewer_rebuilds():
    """skin_steps gives the fast spheres wider skins of their own: the lists are rebuilt
    less often and every touching pair is still in them, in the same order, so on one
    thread the trajectory is the same to the bit (on more threads the work split moves with
    the rebuilds, and with it the rounding of the force sums)."""
    a = _pour(skin=1e-4, nsteps=1500, skin_steps=0.0)
    b = _pour(skin=1e-4, nsteps=1500, skin_steps=50.0)
    assert b.stats.rebuilds < 0.7 * a.stats.rebuilds
    assert a.contacts_seen == b.contacts_seen and max(a.contacts_seen) > 0
    np.testing.assert_array_equal(b.positions, a.positions)
    np.testing.assert_array_equal(b.velocities, a.velocities)
    np.testing.assert_array_equal(b.angular_velocities, a.angular_velocities)


@pytest.mark.parametrize("bad", [-1.0, float("nan"), float("inf"), "many"])
def test_skin_steps_must_be_a_finite_number_of_steps(bad):
    with pytest.raises(dem.DemInputError, match="skin_steps"):
        dem.Simulation(skin_steps=bad)
    sim = dem.Simulation()
    with pytest.raises(dem.DemInputError, match="skin_steps"):
        sim.skin_steps = bad
    assert sim.skin_steps == SKIN_STEPS     # the refused value left nothing behind
