"""Spatial renumbering of a running simulation (Simulation.sort_spatially): the physical
state, the contact and wall histories, the bonds and the neighbour list move with the
particles, so a sorted run goes on as the unsorted one does, up to the rounding of the
reordered force sums."""
import numpy as np
import pytest

import dem

SEED = dem.SeedTemplate.ellipsoid(0.009, 0.005, 0.004, 3)
R_FREE = 0.002


def _heaps(rolling_model):
    """Two heaps of clumps with free spheres on top, inserted in a mixed order (free spheres
    before and after the clumps, the heaps interleaved), on a floor."""
    from scipy.spatial.transform import Rotation

    sim = dem.Simulation(gravity=(0.0, 0.0, -9.81), threads=1)
    m = sim.add_material("seed", density=1000.0, shear_modulus=5e6, poisson=0.3)
    sim.set_interaction(m, m, restitution=0.4, friction=0.5, rolling_friction=0.05,
                        rolling_model=rolling_model)
    sim.add_wall(dem.Plane(point=(0, 0, 0), normal=(0, 0, 1)), m, name="floor")
    g = np.arange(3) * 0.0095
    groups = []
    for x0 in (0.0, 0.05):
        C = np.array([(x0 + a + 0.004 * (k % 2), b + 0.004 * (k % 2), 0.005 + 0.0095 * k)
                      for k in range(3) for a in g for b in g])
        groups.append((C, C[:9] + np.array([0.002, 0.002, 0.0285])))
    q = Rotation.random(27, random_state=3).as_quat(scalar_first=True)
    sim.add_spheres(m, groups[1][1], R_FREE)
    sim.add_clumps(SEED, m, groups[0][0], q)
    sim.add_clumps(SEED, m, groups[1][0], q)
    sim.add_spheres(m, groups[0][1], R_FREE)
    sim.skin = 0.3 * R_FREE
    sim.set_time_step(0.2)
    return sim


@pytest.mark.parametrize("rolling_model", ["epsd", "constant_torque"])
def test_a_sorted_run_goes_on_as_the_unsorted_one(rolling_model):
    """Sliding contacts (tangential history), the rolling springs of epsd (rolling history)
    and the floor contacts carry across the renumbering.  Pairs whose roles swap (the lower
    index was j, now it is i) must have their history's sign flipped: without the flip the
    two runs part by up to 2.3e-7 m within the 0.02 s compared here, 36 of 540 coordinates
    beyond the 1e-10 m allowed (checked by hand on the epsd case)."""
    a, b = _heaps(rolling_model), _heaps(rolling_model)
    a.run(0.1)
    b.run(0.1)
    assert np.abs(b._hist).max() > 0 and np.abs(b._whist).max() > 0
    if rolling_model == "epsd":
        assert np.abs(b._hroll).max() > 0
    perm, corder = b.sort_spatially()
    assert not np.array_equal(perm, np.arange(b.n_particles))   # the order did change
    np.testing.assert_array_equal(np.sort(perm), np.arange(b.n_particles))
    np.testing.assert_array_equal(b.positions, a.positions[perm])
    np.testing.assert_array_equal(b.clump_positions, a.clump_positions[corder])
    # members stay with their clump, contiguous
    clumps = b.sphere_clumps
    for c in range(b.n_clumps):
        idx = np.flatnonzero(clumps == c)
        assert idx.size == SEED.n_spheres and np.all(np.diff(idx) == 1)
        np.testing.assert_array_equal(a.sphere_clumps[perm[idx]], corder[c])
    assert b.n_pair_contacts == a.n_pair_contacts
    a.run(0.02)
    b.run(0.02)
    np.testing.assert_allclose(b.positions, a.positions[perm], rtol=0, atol=1e-10)
    np.testing.assert_allclose(b.clump_angular_velocities,
                               a.clump_angular_velocities[corder], rtol=0, atol=1e-6)


def test_bonds_follow_the_renumbering():
    """A bonded chain inserted in a scrambled order: after the sort every bond joins the same
    two spheres (by position) and the chain under gravity moves as the unsorted one."""
    order = np.array([5, 2, 7, 0, 3, 6, 1, 4])
    P = np.array([[0.004 * k, 0.0, 0.05] for k in range(8)])[order]
    sims = []
    for _ in range(2):
        sim = dem.Simulation(gravity=(0.0, 0.0, -9.81), threads=1)
        m = sim.add_material("m", density=1000.0, shear_modulus=5e6, poisson=0.3)
        sim.set_interaction(m, m, restitution=0.4, friction=0.5)
        sim.add_spheres(m, P, R_FREE)
        where = {int(k): i for i, k in enumerate(order)}
        for k in range(7):
            sim.add_bond(where[k], where[k + 1], normal_stiffness=1e10, shear_stiffness=5e9,
                         radius=0.001, normal_strength=1e9, shear_strength=1e9)
        sim.set_time_step(0.2)
        sim.run(0.002)
        sims.append(sim)
    a, b = sims
    perm, _ = b.sort_spatially()
    for key in ("i", "j"):
        np.testing.assert_array_equal(b.positions[b.bonds[key]], a.positions[a.bonds[key]])
    a.run(0.005)
    b.run(0.005)
    np.testing.assert_allclose(b.positions, a.positions[perm], rtol=0, atol=1e-12)


def test_sorting_brings_neighbours_close_in_memory():
    """Spheres of a packed block inserted in random order: after the sort the index gap of
    the neighbour-list pairs is a small fraction of what it was."""
    rng = np.random.default_rng(0)
    g = np.arange(12) * 0.0021
    P = np.array([(x, y, z + 0.0011) for x in g for y in g for z in g])
    P = P[rng.permutation(len(P))]
    sim = dem.Simulation(gravity=(0.0, 0.0, 0.0), threads=1)
    m = sim.add_material("m", density=1000.0, shear_modulus=5e6, poisson=0.3)
    sim.set_interaction(m, m, restitution=0.4, friction=0.5)
    sim.add_spheres(m, P, 0.001)
    sim.set_time_step(0.2)
    sim.run_steps(1)

    def gap():
        rows = np.repeat(np.arange(sim.n_particles), np.diff(sim._start))
        return float(np.mean(np.abs(sim._nbr - rows)))

    before = gap()
    sim.sort_spatially()
    assert gap() < 0.2 * before
    sim.run_steps(5)            # and the run goes on from the sorted state


def test_a_bad_cell_size_is_named():
    sim = _heaps("constant_torque")
    with pytest.raises(dem.DemInputError, match=r"sort_spatially: cell = -1.0 must be a finite"):
        sim.sort_spatially(cell=-1.0)


def test_particles_added_through_a_wall_are_refused_before_the_sort_hides_them():
    """The insertion check finds the particles added since the last run by index; a sort in
    between would scatter them, so it runs the check first."""
    sim = _heaps("constant_torque")
    sim.run_steps(2)
    m = sim.materials[0]
    sim.add_spheres(m, [[0.2, 0.0, 0.0005]], R_FREE)        # 1.5 mm into the floor
    with pytest.raises(dem.DemInputError, match=r"inserted through a wall"):
        sim.sort_spatially()
