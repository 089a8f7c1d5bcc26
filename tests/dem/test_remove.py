"""Taking particles out of a running simulation (Simulation.remove, remove_below), and free
spheres mixed with clumps in any insertion order."""
import numpy as np
import pytest

import dem

SEED = dem.SeedTemplate.ellipsoid(0.009, 0.005, 0.004, 3)
R_FREE = 0.002


def _sim(floor=True):
    sim = dem.Simulation(gravity=(0.0, 0.0, -9.81), threads=1)
    m = sim.add_material("seed", density=1000.0, shear_modulus=5e6, poisson=0.3)
    sim.set_interaction(m, m, restitution=0.4, friction=0.5, rolling_friction=0.05)
    if floor:
        sim.add_wall(dem.Plane(point=(0, 0, 0), normal=(0, 0, 1)), m, name="floor")
    return sim, m


def _group(x0, n_side=3, layers=3):
    """Clump and sphere start positions of one heap at x0: layers of seeds on a grid just
    wider than a seed (9.5 mm), each layer shifted by 4 mm, free spheres above."""
    g = np.arange(n_side) * 0.0095
    C = np.array([(x0 + a + 0.004 * (k % 2), b + 0.004 * (k % 2), 0.005 + 0.0095 * k)
                  for k in range(layers) for a in g for b in g])
    S = C[: n_side * n_side] + np.array([0.002, 0.002, 0.0095 * layers])
    return C, S


def _orientations(n, seed):
    from scipy.spatial.transform import Rotation
    return Rotation.random(n, random_state=seed).as_quat(scalar_first=True)


def test_a_removed_group_leaves_the_other_as_if_it_had_never_been_there():
    """Two heaps 0.5 m apart on one floor: the one at x = 0.5 m is added first (its free
    spheres before, its clumps after the other heap's clumps), so removing it shifts every
    index of the other heap.  Sliding and rolling contacts carry history through the
    removal; the heap left must go on exactly as a simulation that only ever had it."""
    C1, S1 = _group(0.0)
    C2, S2 = _group(0.5)
    q1, q2 = _orientations(len(C1), 1), _orientations(len(C2), 2)
    a, ma = _sim()
    a.add_spheres(ma, S2, R_FREE)
    a.add_clumps(SEED, ma, C1, q1)
    a.add_clumps(SEED, ma, C2, q2)
    a.add_spheres(ma, S1, R_FREE)
    b, mb = _sim()
    b.add_clumps(SEED, mb, C1, q1)
    b.add_spheres(mb, S1, R_FREE)
    for s in (a, b):
        s.skin = 0.3 * R_FREE
        s.set_time_step(0.2)
    a.run(0.12)
    b.run(0.12)
    # contacts with history in use, between particles and with the floor
    assert b.n_pair_contacts >= 5 and b.n_wall_contacts >= 10
    assert np.abs(b._hist).max() > 0 and np.abs(b._whist).max() > 0
    n2 = len(S2) + SEED.n_spheres * len(C2)
    gone = a.remove(spheres=np.arange(len(S2)), clumps=np.arange(len(C1), len(C1) + len(C2)))
    assert gone == n2 and a.stats.removed == n2
    assert a.n_particles == b.n_particles and a.n_clumps == b.n_clumps
    np.testing.assert_array_equal(a.sphere_clumps, b.sphere_clumps)
    np.testing.assert_array_equal(a.positions, b.positions)
    a.run(0.08)
    b.run(0.08)
    np.testing.assert_allclose(a.positions, b.positions, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.clump_angular_velocities, b.clump_angular_velocities,
                               rtol=0, atol=1e-9)


def test_free_spheres_added_before_clumps_stay_free():
    """A sphere added before a clump is not one of its members (it used to be taken into
    the first clump's member range and moved with it)."""
    sim, m = _sim()
    sim.gravity = np.zeros(3)
    sim.add_spheres(m, [[1.0, 0.0, 0.5]], R_FREE, velocities=[[0.0, 0.1, 0.0]])
    sim.add_clumps(SEED, m, [[0.0, 0.0, 0.5]], velocities=[[0.2, 0.0, 0.0]])
    sim.add_spheres(m, [[-1.0, 0.0, 0.5]], R_FREE)
    sim.set_time_step(0.2)
    sim.run(0.1)
    t = sim.time
    np.testing.assert_allclose(sim.positions[0], [1.0, 0.1 * t, 0.5], atol=1e-12)
    np.testing.assert_allclose(sim.positions[-1], [-1.0, 0.0, 0.5], atol=1e-12)
    np.testing.assert_allclose(sim.clump_positions[0], [0.2 * t, 0.0, 0.5], atol=1e-12)
    assert np.array_equal(sim.sphere_clumps, [-1, 0, 0, 0, -1])


def test_sink_removes_what_falls_below_it():
    sim, m = _sim(floor=False)
    C, S = _group(0.0, n_side=2, layers=1)
    sim.add_clumps(SEED, m, C + [0, 0, 0.02])
    sim.add_spheres(m, S, R_FREE)
    sim.set_time_step(0.2)
    removed = 0
    while sim.n_particles:
        sim.run(0.01)
        z_clumps, z_free = sim.clump_positions[:, 2], sim.positions[sim.sphere_clumps < 0, 2]
        expect = SEED.n_spheres * int((z_clumps < 0).sum()) + int((z_free < 0).sum())
        got = sim.remove_below(0.0)
        assert got == expect
        removed += got
        assert np.all(sim.clump_positions[:, 2] >= 0)
    assert removed == sim.stats.removed == SEED.n_spheres * len(C) + len(S)
    assert sim.remove_below(0.0) == 0


def test_bonds_follow_the_removal():
    sim, m = _sim()
    P = np.array([[0.0, 0, 0.01], [0.004, 0, 0.01], [0.008, 0, 0.01], [0.012, 0, 0.01]])
    sim.add_spheres(m, P, R_FREE)
    for i in range(3):
        sim.add_bond(i, i + 1, normal_stiffness=1e10, shear_stiffness=5e9, radius=0.001,
                     normal_strength=1e9, shear_strength=1e9)
    assert sim.remove(spheres=[1]) == 1
    bonds = sim.bonds
    assert sim.n_bonds == 1
    np.testing.assert_allclose(sim.positions[bonds["i"][0]], P[2])
    np.testing.assert_allclose(sim.positions[bonds["j"][0]], P[3])


def test_bad_removals_are_named():
    sim, m = _sim()
    sim.add_clumps(SEED, m, [[0, 0, 0.01]])
    sim.add_spheres(m, [[0.02, 0, 0.01]], R_FREE)
    with pytest.raises(dem.DemInputError, match=r"sphere 0 is a member of clump 0"):
        sim.remove(spheres=[0])
    with pytest.raises(dem.DemInputError, match=r"spheres mask must have shape \(4,\)"):
        sim.remove(spheres=np.ones(3, bool))
    with pytest.raises(dem.DemInputError, match=r"clumps indices must be integers in \[0, 0\]"):
        sim.remove(clumps=[1])
    with pytest.raises(dem.DemInputError, match=r"remove_below: z = 'floor' must be a finite"):
        sim.remove_below("floor")
    assert sim.remove() == 0 and sim.remove(spheres=[], clumps=[]) == 0
    assert sim.n_particles == 4
