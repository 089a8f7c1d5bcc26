"""Engine-level checks: energy conservation, a settled pack at rest, determinism, the time
step limit, recorders, and clear errors on bad input."""
import math

import numba
import numpy as np
import pytest

import dem

R = 2e-3
RHO = 1000.0


def _box_of_spheres(n=120, seed=3, model=None, restitution=1.0, friction=0.0, gravity=(0, 0, 0),
                    threads=None, speed=0.5, **interaction):
    sim = dem.Simulation(gravity=gravity, contact_model=model, threads=threads)
    m = sim.add_material("m", density=RHO, shear_modulus=1e7, poisson=0.3)
    sim.set_interaction(m, m, restitution=restitution, friction=friction, **interaction)
    L = 0.03
    pos = dem.factory.random_in_box(n, R, (0, 0, 0), (L, L, L), seed=seed, gap=1e-4)
    rng = np.random.default_rng(seed)
    vel = rng.normal(0, speed, (n, 3))
    sim.add_spheres(m, positions=pos, radii=R, velocities=vel)
    for axis in range(3):
        for side in (0, 1):
            normal = np.zeros(3)
            normal[axis] = 1.0 if side == 0 else -1.0
            point = np.zeros(3)
            point[axis] = side * L
            sim.add_wall(dem.Plane(point=point, normal=normal), m)
    return sim


def test_elastic_frictionless_box_conserves_energy():
    """e = 1, no friction: kinetic + elastic (Hertz, 8/15 E* sqrt(R*) delta^(5/2)) energy is
    conserved by velocity Verlet to 1e-3 over 10^4 steps."""
    sim = _box_of_spheres(model=dem.ContactModel(tangential="none", rolling="none"))
    sim.set_time_step(0.1)
    e0 = sim.total_energy()
    energies, contacts = [], []
    for _ in range(20):
        sim.run_steps(500)
        energies.append(sim.total_energy())
        contacts.append(sim.n_pair_contacts + sim.n_wall_contacts)
    assert sim.stats.steps == 10_000
    drift = np.max(np.abs(np.array(energies) - e0)) / e0
    assert drift < 1e-3, drift
    # and the test is not vacuous: contacts were open while the energy was sampled, and the
    # spheres moved far enough to rebuild the lists many times
    assert max(contacts) > 0
    assert sim.stats.rebuilds > 10


def test_inelastic_box_loses_energy():
    sim = _box_of_spheres(restitution=0.5, friction=0.3)
    sim.set_time_step(0.2)
    e0 = sim.total_energy()
    sim.run_steps(5000)
    assert sim.total_energy() < 0.8 * e0


def _settled_cylinder():
    sim = dem.Simulation(gravity=(0, 0, -9.81))
    m = sim.add_material("m", density=RHO, shear_modulus=5e6, poisson=0.3)
    sim.set_interaction(m, m, restitution=0.3, friction=0.5, rolling_friction=0.1,
                        rolling_model="epsd")
    pos = dem.factory.random_in_cylinder(200, R, (0, 0), 0.012, 0.0, 0.08, seed=1)
    sim.add_spheres(m, positions=pos, radii=R)
    sim.add_wall(dem.Plane(point=(0, 0, 0), normal=(0, 0, 1)), m)
    sim.add_wall(dem.Cylinder(radius=0.012, height=0.1), m)
    sim.set_time_step(0.2)
    return sim


def test_settling_counts_only_particles_above_the_given_height(make_sim):
    """A sphere at rest and one falling away below z = 0 (no gravity: it keeps 1 m/s): the
    falling one holds the run, unless the criterion counts only what is above z = 0."""
    sim, m = make_sim()
    sim.add_spheres(m, positions=[[0, 0, 0.1], [0, 0, -0.1]], radii=1e-3,
                    velocities=[[0, 0, 0], [0, 0, -1.0]])
    sim.set_time_step(0.2)
    assert not sim.run_until_settled(max_time=0.05, rms_speed=0.01)
    assert sim.kinetic_energy(above=0.0) == 0.0 < sim.kinetic_energy()
    assert sim.run_until_settled(max_time=0.05, rms_speed=0.01, above=0.0)
    with pytest.raises(dem.DemInputError, match=r"above = 'top' must be a finite height"):
        sim.run_until_settled(max_time=0.05, above="top")


def test_settled_pack_in_cylinder_stays_at_rest():
    sim = _settled_cylinder()
    assert sim.run_until_settled(max_time=1.5, rms_speed=1e-3)
    p0 = sim.positions
    sim.run(0.2)
    drift = np.linalg.norm(sim.positions - p0, axis=1).max()
    assert drift < 0.01 * R
    v_rms = math.sqrt(2 * sim.kinetic_energy() / sim.masses.sum())
    assert v_rms < 1e-3
    assert sim.coordination_number() > 3.0


def test_same_inputs_same_bits_and_split_runs():
    """The same inputs give the same bits.  A run split into calls is the same run to
    rounding, not to the bit: the step at a call's boundary takes another path through the
    kernels (the last step's half kick, then kick_drift at the next call, where inside a
    call one fused kick does both) and rounds otherwise now and then (an ulp or two in a
    velocity: 3.5e-18 m after 3 x 1,000 steps of this box, 1.7e-14 m after 30 x 100,
    measured); a chaotic flow amplifies that into another realisation (docs/engine.md, "Threads and reproducibility")."""
    a, b, c = (_box_of_spheres(restitution=0.4, friction=0.5, gravity=(0, 0, -9.81), threads=1)
               for _ in range(3))
    for s in (a, b, c):
        s.set_time_step(0.2)
    a.run_steps(3000)
    c.run_steps(3000)
    assert np.array_equal(a.positions, c.positions)
    assert np.array_equal(a.angular_velocities, c.angular_velocities)
    for n in [100] * 30:
        b.run_steps(n)
    assert b.stats.steps == 3000
    assert np.abs(a.positions - b.positions).max() < 1e-9        # m; spheres of R = 2 mm
    assert np.abs(a.velocities - b.velocities).max() < 1e-6      # m/s


def test_two_threads_bit_identical_between_runs():
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("numba has a single thread on this machine")
    runs = []
    for _ in range(2):
        s = _box_of_spheres(restitution=0.4, friction=0.5, gravity=(0, 0, -9.81), threads=2)
        s.set_time_step(0.2)
        s.run_steps(2000)
        runs.append(s.positions)
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    assert np.array_equal(runs[0], runs[1])


def test_two_threads_give_the_loads_of_one():
    """A dense jumble of spheres and clumps numbered at random, so that most contacts join
    particles of the two threads' chunks: after one step the velocities on two threads are
    those on one to rounding (the threads' pair buffers are summed in another order).  A
    contact lost between the buffers (pair_forces marks the blocks of particles it wrote,
    the per-particle pass reads only those) would change a velocity by a whole contact."""
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("numba has a single thread on this machine")
    from dem.templates import SeedTemplate
    rng = np.random.default_rng(11)
    g = np.stack(np.meshgrid(*[np.arange(8)] * 3, indexing="ij"), -1).reshape(-1, 3)
    spheres = 1.9 * R * g + rng.normal(0.0, 0.05 * R, g.shape)         # ~5 % overlaps
    clumps = (np.array([3.1, 1.9, 1.9]) * R * g[:256] + [0.0, 0.0, 16 * R]
              + rng.normal(0.0, 0.05 * R, (256, 3)))
    two = SeedTemplate([[-0.6 * R, 0, 0], [0.6 * R, 0, 0]], [R, R])
    order = rng.permutation(len(spheres) + len(clumps))
    out = []
    for threads in (1, 2):
        sim = dem.Simulation(gravity=(0, 0, -9.81), threads=threads)
        m = sim.add_material("m", density=RHO, shear_modulus=1e7, poisson=0.3)
        sim.set_interaction(m, m, restitution=0.4, friction=0.5, rolling_friction=0.1)
        for k in np.array_split(order, 16):      # spheres and clumps interleaved in memory
            sim.add_spheres(m, positions=spheres[k[k < len(spheres)]], radii=R)
            c = k[k >= len(spheres)] - len(spheres)
            if len(c):
                sim.add_clumps(two, m, positions=clumps[c])
        sim.set_time_step(0.2)
        sim.run_steps(1)
        assert sim.n_pair_contacts > 1500
        out.append((sim.velocities.copy(), sim.clump_velocities.copy(),
                    sim.clump_angular_velocities.copy()))
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    for a, b in zip(*out):
        assert np.abs(a - b).max() <= 1e-9 * np.abs(a).max() + 1e-15


def _touching_entries(sim):
    """For each entry of the pair list: whether its two spheres overlap now."""
    start, nbr, pos, rad = sim._start, sim._nbr, sim.positions, sim._rad
    rows = np.repeat(np.arange(len(start) - 1), np.diff(start))
    d = np.linalg.norm(pos[rows] - pos[nbr], axis=1)
    return rows, nbr, d < rad[rows] + rad[nbr]


@pytest.mark.parametrize("rolling", ["constant_torque", "epsd"])
def test_a_contact_that_ends_forgets_its_history(rolling):
    """Only a touching list entry holds a tangential (and, for epsd, a rolling) history; a
    pair that separates starts its next contact from zero.  Checked after each of many short
    calls (each a fresh pass of the kernels, some with a list rebuild), on a frictional gas
    whose contacts keep starting and ending."""
    # elastic: a damped contact often ends pulled (F_n < 0), and its Coulomb cap of zero
    # then clears the tangential history itself; an elastic one ends pushing
    sim = _box_of_spheres(n=150, seed=5, model=dem.ContactModel(rolling=rolling),
                          restitution=1.0, friction=0.3, rolling_friction=0.05,
                          rolling_model=rolling)
    sim.set_time_step(0.2)
    before = set()
    ended = held = 0
    for _ in range(60):
        sim.run_steps(13)
        rows, cols, touching = _touching_entries(sim)
        hist = np.abs(sim._hist).sum(axis=1) > 0
        if rolling == "epsd":
            hist |= np.abs(sim._hroll).sum(axis=1) > 0
        assert not np.any(hist & ~touching)
        held += int(np.count_nonzero(hist & touching))
        now = {(int(i), int(j)) for i, j, t in zip(rows, cols, touching) if t}
        ended += len(before - now)
        before = now
    assert sim.stats.rebuilds > 12 and ended > 20 and held > 20


def test_different_seed_different_state():
    a = _box_of_spheres(seed=1)
    b = _box_of_spheres(seed=2)
    assert not np.allclose(a.positions, b.positions)


def test_recorders_and_energy_history():
    sim = _box_of_spheres(restitution=0.5, friction=0.3, gravity=(0, 0, -9.81))
    sim.set_time_step(0.2)
    sim.record_energy(every=0.002)
    calls = []
    sim.add_recorder(0.005, lambda s: calls.append(s.time))
    sim.run(0.02)
    t = np.array(sim.history["time"])
    assert len(t) == 10
    np.testing.assert_allclose(np.diff(t), 0.002, rtol=0.05)
    assert len(calls) == 4
    assert all(k in sim.history for k in ("kinetic_translational", "elastic", "pair_contacts"))


def test_time_step_limit_is_an_error():
    sim = _box_of_spheres()
    tr = sim.rayleigh_time()
    with pytest.raises(dem.DemInputError, match="stability limit"):
        sim.set_time_step(seconds=1.5 * tr)
    with pytest.raises(dem.DemInputError, match="fraction"):
        sim.set_time_step(fraction=1.5)
    with pytest.raises(dem.DemInputError, match="seconds"):
        sim.set_time_step(seconds=-1.0)
    with pytest.raises(dem.DemInputError, match="must be a number"):
        sim.set_time_step(seconds="1e-5 s")
    with pytest.raises(dem.DemInputError, match="fraction"):
        sim.set_time_step(fraction=None)
    with pytest.raises(AttributeError):      # one way to set it: the property only reads
        sim.time_step = 1e-6
    dt = sim.set_time_step(0.2)
    assert dt == pytest.approx(0.2 * tr)
    # SPEC: T_R = pi R sqrt(rho/G) / (0.1631 nu + 0.8766)
    assert tr == pytest.approx(math.pi * R * math.sqrt(RHO / 1e7) / (0.1631 * 0.3 + 0.8766))


@pytest.mark.parametrize("kwargs, match", [
    (dict(density=-1.0, shear_modulus=1e7, poisson=0.3), "density"),
    (dict(density=1000.0, shear_modulus=0.0, poisson=0.3), "shear_modulus"),
    (dict(density=1000.0, shear_modulus=1e7, poisson=0.5), r"poisson = 0.5 is outside the allowed range \[0, 0.5\)"),
    (dict(density=1000.0, shear_modulus=1e7, poisson=-0.1), "poisson"),
])
def test_bad_material(kwargs, match):
    sim = dem.Simulation()
    with pytest.raises(dem.DemInputError, match=match):
        sim.add_material("m", **kwargs)


@pytest.mark.parametrize("kwargs, match", [
    (dict(restitution=0.0, friction=0.3), r"restitution = 0.0 is outside the allowed range \(0, 1\]"),
    (dict(restitution=1.2, friction=0.3), "restitution"),
    (dict(restitution=0.5, friction=-0.1), "friction"),
    (dict(restitution=0.5, friction=0.3, rolling_friction=-0.01), "rolling_friction"),
    (dict(restitution=0.5, friction=0.3, rolling_model="spring"), "valid rolling laws: cdt, constant_torque, constant_torque_effective, constant_torque_fixed, constant_torque_member, epsd, none"),
])
def test_bad_interaction(kwargs, match):
    sim = dem.Simulation()
    m = sim.add_material("m", density=1000.0, shear_modulus=1e7, poisson=0.3)
    with pytest.raises(dem.DemInputError, match=match):
        sim.set_interaction(m, m, **kwargs)


def test_bad_particles_and_walls():
    sim = dem.Simulation()
    m = sim.add_material("m", density=1000.0, shear_modulus=1e7, poisson=0.3)
    with pytest.raises(dem.DemInputError, match="radii must be > 0"):
        sim.add_spheres(m, positions=[[0, 0, 0], [1, 1, 1]], radii=[1e-3, -1e-3])
    with pytest.raises(dem.DemInputError, match=r"shape \(N, 3\)"):
        sim.add_spheres(m, positions=[[0, 0]], radii=1e-3)
    with pytest.raises(dem.DemInputError, match="unknown material"):
        sim.add_spheres("steel", positions=[[0, 0, 0]], radii=1e-3)
    with pytest.raises(dem.DemInputError, match="unknown tangential contact law 'glue'"):
        dem.ContactModel(tangential="glue")
    sim.add_spheres(m, positions=[[0, 0, 0.5e-3]], radii=1e-3)
    sim.add_wall(dem.Plane(point=(0, 0, 0), normal=(0, 0, 1)), m, name="floor")
    with pytest.raises(dem.DemInputError, match="no interaction set for material pair"):
        sim.run(1e-4)
    sim.set_interaction(m, m, restitution=0.5, friction=0.3)
    with pytest.raises(dem.DemInputError, match="inserted through a wall.*'floor'"):
        sim.run(1e-4)
    with pytest.raises(dem.DemInputError, match="radius"):
        dem.Cylinder(radius=-1.0)


def test_the_type_a_lever_variants_share_one_compiled_kernel():
    """The member, effective and fixed variants of type A differ only in the lever, which
    the kernels read from the interaction table: one kernel module for the three (one
    compilation); SPEC's type A and every other law have their own.  That each takes its own
    lever is checked in test_clumps.py."""
    from dem.contact.rolling import LEVER_EFFECTIVE, LEVER_FIXED, LEVER_NONE, LEVER_SPHERE

    names = ("constant_torque_member", "constant_torque_effective", "constant_torque_fixed")
    models = [dem.ContactModel(rolling=r) for r in names]
    assert len({id(m.kernels()) for m in models}) == 1
    assert [m.rolling_lever_kind for m in models] == [LEVER_SPHERE, LEVER_EFFECTIVE, LEVER_FIXED]
    spec = dem.ContactModel(rolling="constant_torque")
    assert spec.rolling_lever_kind == LEVER_NONE
    assert spec.kernels() is not models[0].kernels()
    assert dem.ContactModel(rolling="cdt").kernels() is not spec.kernels()


def test_state_getters_are_read_only_copies_and_the_setters_write():
    """``sim.positions[i] = x`` would change a copy and nothing else: the getters return
    read-only copies, so that raises; assigning the whole array changes the state."""
    sim = dem.Simulation(gravity=(0.0, 0.0, 0.0), threads=1)
    m = sim.add_material("m", density=1000.0, shear_modulus=1e7, poisson=0.3)
    sim.add_spheres(m, [[0.0, 0.0, 0.0], [0.01, 0.0, 0.0]], 1e-3)
    for name in ("positions", "velocities", "angular_velocities", "radii", "masses", "forces"):
        with pytest.raises(ValueError, match="read-only"):
            getattr(sim, name)[0, ...] = 1.0
    P = np.array(sim.positions)
    P[0, 2] = 0.005
    sim.positions = P
    assert sim.positions[0, 2] == 0.005
