"""Multi-sphere seeds: templates, union mass properties, rigid-clump dynamics.

Closed-form references: torque-free rigid body (Landau & Lifshitz, Mechanics, sections 36-37:
angular momentum and kinetic energy conserved; rotation about the axis of the middle
principal moment unstable, about the largest and smallest stable); a body on an incline
holds while tan(theta) < mu and slides with a = g (sin theta - mu cos theta) above.
"""
import math

import numpy as np
import pytest

import dem
from dem.templates import SeedTemplate, union_mass_properties

L, W, T = 9.32e-3, 5.00e-3, 4.57e-3        # Study A's seed axes (docs/sources.md)


def voxel_mass_properties(c, r, density, h):
    """Independent estimate: mid-points of a voxel grid of pitch h inside the union."""
    lo = (c - r[:, None]).min(0)
    hi = (c + r[:, None]).max(0)
    xs = [np.arange(lo[d] + h / 2, hi[d], h) for d in range(3)]
    Y, Z = np.meshgrid(xs[1], xs[2], indexing="ij")
    Y, Z = Y.ravel(), Z.ravel()
    n = 0
    s1 = np.zeros(3)
    s2 = np.zeros((3, 3))
    for x in xs[0]:
        P = np.column_stack([np.full(Y.size, x), Y, Z])
        q = P[(((P[:, None, :] - c[None]) ** 2).sum(2) <= r ** 2).any(1)]
        n += q.shape[0]
        s1 += q.sum(0)
        s2 += q.T @ q
    V = n * h ** 3
    com = s1 * h ** 3 / V
    sec = density * (s2 * h ** 3 - V * np.outer(com, com))
    return V, density * V, com, np.trace(sec) * np.eye(3) - sec


@pytest.mark.parametrize("template", [
    SeedTemplate.ellipsoid(L, W, T, 5),
    SeedTemplate([[0, 0, 0], [3e-3, 1e-3, 0], [5e-3, 1.5e-3, 1e-3]], [2e-3, 1.5e-3, 1e-3]),
], ids=["ellipsoid-5", "explicit-3"])
def test_union_mass_and_inertia_match_a_voxel_grid(template):
    rho = 1063.0
    m, com, inertia = template.mass_properties(rho)
    c, r = template.sphere_centers, template.sphere_radii
    Vv, mv, comv, Iv = voxel_mass_properties(c, r, rho, h=r.min() / 40)
    assert m == pytest.approx(mv, rel=5e-3)
    assert np.abs(com - comv).max() < 5e-3 * r.max()
    assert np.abs(inertia - Iv).max() < 5e-3 * np.abs(Iv).max()
    # the sum of the sphere masses counts the overlaps twice
    assert m < rho * (4 / 3 * math.pi * r ** 3).sum() * 0.999
    assert np.abs(com).max() < 1e-12       # the template's origin is the centre of mass


def test_single_sphere_union_is_exact():
    V, m, com, inertia = union_mass_properties([[1e-3, 0, 0]], [2e-3], 1000.0)
    m_th = 1000.0 * 4 / 3 * math.pi * 8e-9
    assert m == pytest.approx(m_th, rel=1e-12)
    assert np.allclose(inertia, 0.4 * m_th * 4e-6 * np.eye(3), rtol=1e-12, atol=0)


@pytest.mark.parametrize("n", [1, 2, 3, 5, 9])
def test_ellipsoid_template_matches_volume_and_reports_fit(n):
    t = SeedTemplate.ellipsoid(L, W, T, n)
    v_ell = math.pi * L * W * T / 6
    assert t.n_spheres == n
    assert t.volume == pytest.approx(v_ell, rel=1e-3)
    assert set(t.fit_error) == {"volume", "length", "width", "thickness"}
    assert abs(t.fit_error["volume"]) < 1e-3
    if n >= 2:
        assert abs(t.fit_error["length"]) < 0.01
        assert max(abs(t.fit_error["width"]), abs(t.fit_error["thickness"])) < 0.10
    # the SPEC's volume formula of the axes (74.98 mm^3; the mean measured seed is 75.13)
    assert t.seed_volume == pytest.approx(74.98e-9, rel=1e-3)
    assert t.compensated_density(954.0) == pytest.approx(954.0 * t.seed_volume / t.volume)


def _sim(gravity=(0.0, 0.0, 0.0), restitution=0.5, friction=0.5, rolling_friction=0.0,
         shear_modulus=1.0e7):
    sim = dem.Simulation(gravity=gravity)
    m = sim.add_material("m", density=1000.0, shear_modulus=shear_modulus, poisson=0.3)
    sim.set_interaction(m, m, restitution=restitution, friction=friction,
                        rolling_friction=rolling_friction)
    return sim, m


def test_one_sphere_clump_moves_exactly_like_a_sphere():
    r = 2e-3
    out = []
    for kind in ("sphere", "clump"):
        sim, m = _sim(gravity=(0, 0, -9.81), friction=0.4, rolling_friction=0.05)
        sim.add_wall(dem.Plane(point=(0, 0, 0), normal=(0, 0, 1)), m)
        p, v, w = [[0, 0, r + 1e-4]], [[0.3, 0.1, -0.5]], [[5.0, -20.0, 3.0]]
        if kind == "sphere":
            sim.add_spheres(m, positions=p, radii=r, velocities=v, angular_velocities=w)
        else:
            sim.add_clumps(SeedTemplate([[0, 0, 0]], [r]), m, positions=p, velocities=v,
                           angular_velocities=w)
        sim.set_time_step(seconds=2e-6)
        sim.run_steps(30000)
        out.append((sim.positions[0], sim.velocities[0], sim.angular_velocities[0]))
    for a, b in zip(*out):
        assert np.allclose(a, b, rtol=1e-9, atol=1e-12)


def _free_body(w, steps=100_000):
    sim, m = _sim()
    t = SeedTemplate.ellipsoid(L, W, T, 5)
    sim.add_clumps(t, m, positions=[[0, 0, 0]], angular_velocities=[w],
                   orientations=[[0.9, 0.1, 0.3, 0.2]])
    sim.set_time_step(seconds=2e-5)
    return sim


def test_free_clump_keeps_angular_momentum_and_energy():
    sim = _free_body([40.0, 25.0, -10.0])
    L0 = sim.clump_angular_momenta[0].copy()
    E0 = sim.kinetic_energy()
    energies = []
    for _ in range(20):
        sim.run_steps(5000)
        energies.append(sim.kinetic_energy())
    assert np.abs(sim.clump_angular_momenta[0] - L0).max() < 1e-12 * np.linalg.norm(L0)
    assert np.abs(np.array(energies) / E0 - 1).max() < 1e-5
    assert np.allclose(sim.clump_positions[0], 0.0)


def test_fast_spin_takes_the_exact_rotation_and_keeps_its_invariants():
    """A body turning by about 0.5 rad a step: its sub-rotations leave the range of the
    vector loop's series for cos and sin (0.2 rad) and go through the exact path
    (bodies._integrate_exact); a slow body beside it stays in the vector loop.  Both keep
    their angular momentum to rounding and their kinetic energy within the splitting's
    bounded error, the fast one to a few per cent at this huge step."""
    sim, m = _sim()
    t = SeedTemplate.ellipsoid(L, W, T, 5)
    sim.add_clumps(t, m, positions=[[0, 0, 0], [0.1, 0, 0]],
                   angular_velocities=[[25000.0, 15000.0, -6000.0], [40.0, 25.0, -10.0]],
                   orientations=[[0.9, 0.1, 0.3, 0.2], [0.9, 0.1, 0.3, 0.2]])
    sim.set_time_step(seconds=2e-5)
    w = np.linalg.norm(sim.clump_angular_velocities, axis=1)
    assert w[0] * 2e-5 > 0.4 and w[1] * 2e-5 < 1e-3
    # where it has turned to after 10 steps (about 5 rad): as with a 100 times finer step
    fine, m2 = _sim()
    fine.add_clumps(t, m2, positions=[[0, 0, 0]],
                    angular_velocities=[sim.clump_angular_velocities[0]],
                    orientations=[[0.9, 0.1, 0.3, 0.2]])
    fine.set_time_step(seconds=2e-7)
    fine.run_steps(1000)
    q0 = sim.clump_orientations[0].copy()
    sim.run_steps(10)
    q, qf = sim.clump_orientations[0], fine.clump_orientations[0]
    assert abs(q @ q0) < 0.9 and abs(q @ qf) > 0.999
    L0 = sim.clump_angular_momenta.copy()
    e0 = 0.5 * np.einsum("bi,bi->b", L0, sim.clump_angular_velocities)
    energies = []
    for _ in range(20):
        sim.run_steps(100)
        energies.append(0.5 * np.einsum("bi,bi->b", sim.clump_angular_momenta,
                                        sim.clump_angular_velocities))
    e = np.array(energies) / e0
    L_err = np.abs(sim.clump_angular_momenta - L0).max()
    assert L_err < 1e-12 * np.linalg.norm(L0, axis=1).max()
    assert np.abs(e[:, 0] - 1).max() < 0.05 and np.abs(e[:, 1] - 1).max() < 1e-6
    assert np.allclose(np.linalg.norm(sim.clump_orientations, axis=1), 1.0, atol=1e-12)


def _body_omega(sim):
    """Angular velocity in the principal frame, ordered by principal moment."""
    from scipy.spatial.transform import Rotation
    R = Rotation.from_quat(sim._bquat[0], scalar_first=True).as_matrix()
    return R.T @ sim.clump_angular_velocities[0]


@pytest.mark.parametrize("axis,flips", [(0, False), (1, True), (2, False)])
def test_only_the_intermediate_axis_is_unstable(axis, flips):
    """Spin about one principal axis, slightly perturbed: about the middle moment the spin
    flips over (the tennis-racket theorem); about the smallest and largest it stays."""
    sim, m = _sim()
    t = SeedTemplate([[-3e-3, 0, 0], [0, 0, 0], [3e-3, 0, 0], [0, 3e-3, 0]],
                     [2e-3, 2.5e-3, 2e-3, 2e-3])   # three distinct principal moments
    sim.add_clumps(t, m, positions=[[0, 0, 0]])
    I = sim.clump_principal_inertia[0]
    assert I[0] < I[1] < I[2] and (I[1] - I[0]) > 0.1 * I[1] and (I[2] - I[1]) > 0.1 * I[1]
    from scipy.spatial.transform import Rotation
    R = Rotation.from_quat(sim._bquat[0], scalar_first=True).as_matrix()
    wb = np.full(3, 1e-3 * 50.0)
    wb[axis] = 50.0
    sim.clump_angular_velocities = [R @ wb]
    sim.set_time_step(seconds=1e-5)
    signs = []
    for _ in range(100):
        sim.run_steps(1000)
        signs.append(np.sign(_body_omega(sim)[axis]))
    assert (min(signs) < 0) == flips


def test_two_sphere_clump_dropped_flat_rebounds_with_input_restitution():
    e, r, v = 0.5, 2e-3, 0.5
    sim, m = _sim(restitution=e)
    sim.add_wall(dem.Plane(point=(0, 0, 0), normal=(0, 0, 1)), m)
    t = SeedTemplate([[-1.5e-3, 0, 0], [1.5e-3, 0, 0]], [r, r])
    sim.add_clumps(t, m, positions=[[0, 0, r + 1e-5]], velocities=[[0, 0, -v]])
    sim.set_time_step(seconds=1e-7)
    for _ in range(400):
        sim.run_steps(100)
        if sim.clump_positions[0, 2] > r + 2e-5:
            break
    assert sim.clump_velocities[0, 2] / v == pytest.approx(e, rel=0.02)
    assert np.abs(sim.clump_angular_velocities[0]).max() < 1e-6    # no spin from a flat drop
    # a single sphere of half the clump's mass rebounds alike (each member carries half)


def test_clump_dropped_on_its_tip_turns_the_right_way():
    """A rod-like clump tilted 30 deg with its lower end (+x) down hits with that end; the
    impulse at the end turns it so that the raised end (-x) falls: rotation about -y."""
    r = 2e-3
    sim, m = _sim(restitution=0.3)
    sim.add_wall(dem.Plane(point=(0, 0, 0), normal=(0, 0, 1)), m)
    t = SeedTemplate([[-3e-3, 0, 0], [0, 0, 0], [3e-3, 0, 0]], [r, r, r])
    th = math.radians(30)
    q = [math.cos(th / 2), 0.0, math.sin(th / 2), 0.0]      # +x end turned down (about +y)
    z0 = 3e-3 * math.sin(th) + r + 1e-5
    sim.add_clumps(t, m, positions=[[0, 0, z0]], orientations=[q], velocities=[[0, 0, -0.5]])
    sim.set_time_step(seconds=1e-7)
    assert sim.positions[2, 2] < sim.positions[0, 2]          # the +x member is the low one
    sim.run_steps(3000)
    w = sim.clump_angular_velocities[0]
    assert w[1] < -1.0 and abs(w[0]) < 1e-6 * abs(w[1]) and abs(w[2]) < 1e-6 * abs(w[1])


def _seed_impact(fraction, on_wall, n_spheres=5):
    """(rebound / impact speed, steps in contact) of Study B's seed (SPEC: 9.04 x 4.66 x
    4.06 mm, G = 9 MPa, e = 0.4; five spheres unless told) dropped flat on plexiglass at
    1.5 m/s, or hitting a second seed end on, at a step of `fraction` of the Rayleigh time of
    its smallest member."""
    t = SeedTemplate.ellipsoid(9.04e-3, 4.66e-3, 4.06e-3, n_spheres)
    sim = dem.Simulation(gravity=(0, 0, 0), threads=1)
    s = sim.add_material("seed", density=979.3, shear_modulus=9e6, poisson=0.3)
    w = sim.add_material("plexiglass", density=1180.0, shear_modulus=1.77e8, poisson=0.499)
    sim.set_interaction(s, s, restitution=0.4, friction=0.3, rolling_friction=0.09)
    sim.set_interaction(s, w, restitution=0.4, friction=0.5, rolling_friction=0.25)
    v0, half = 1.5, 0.5 * 9.04e-3 + 2e-4
    if on_wall:
        sim.add_clumps(t, s, [[0, 0, t.sphere_radii.max() + 3e-4]], velocities=[[0, 0, -v0]])
    else:
        sim.add_clumps(t, s, [[-half, 0, 0], [half, 0, 0]],
                       velocities=[[0.5 * v0, 0, 0], [-0.5 * v0, 0, 0]])
    # the plate under the falling seed; far below the colliding pair
    sim.add_wall(dem.Plane(point=(0, 0, 0.0 if on_wall else -0.02), normal=(0, 0, 1)), w)
    sim.set_time_step(fraction)
    touched = 0
    for _ in range(100000):
        sim.run_steps(1)
        c = sim.n_pair_contacts + sim.n_wall_contacts
        touched += c > 0
        if touched and c == 0:
            break
    V = sim.clump_velocities
    return abs(V[0, 2] if on_wall else V[1, 0] - V[0, 0]) / v0, touched


# (fraction of the Rayleigh time, fewest steps an impact takes, largest relative error)
SEED_IMPACT_CASES = [(0.4, 15, 0.015), (0.8, 8, 0.025)]


@pytest.mark.parametrize("on_wall", [True, False], ids=["seed-wall", "seed-seed"])
@pytest.mark.parametrize("fraction,min_steps,rel", SEED_IMPACT_CASES)
def test_seed_impact_is_resolved_at_a_large_fraction_of_the_rayleigh_time(on_wall, fraction,
                                                                          min_steps, rel):
    """The Rayleigh time of a clump's smallest member ignores that the member carries a
    share of the whole seed: a seed's impact lasts far longer than that time.  At 40 % of it
    the impact still takes more than 15 steps and its outcome stays within 1.5 % of a step
    20 times smaller (measured: -0.9 % on the wall, -0.8 % seed on seed); at 80 %, 9 steps and
    within 2.5 % (measured: -1.5 % and -1.8 %).  A free sphere of that radius is not: at 80 %
    its rebound is 0.53 too high at 2 m/s and it gains energy at 3 m/s
    (benchmarks/step_fraction_impacts.py)."""
    ref, n_ref = _seed_impact(0.02, on_wall)
    out, n = _seed_impact(fraction, on_wall)
    assert n >= min_steps and n_ref >= 15 * 20
    assert out == pytest.approx(ref, rel=rel)


def test_a_members_step_limit_is_its_rayleigh_time_scaled_to_the_mass_its_contacts_move():
    """Simulation.step_limit: a free sphere's limit is its Rayleigh time; a clump member's is
    its Rayleigh time times sqrt(3.5 m_c / m), at least 1, m_c = 1 / (1/M + (|d| + r)^2 /
    I_min) the least mass a contact on it moves and m / 3.5 the same for a free sphere of its
    size.  Study B's 5-sphere seed: 1.81 times the Rayleigh time of its smallest member, set
    by its end spheres; a free sphere beside it brings the limit back to its own."""
    rho, G, nu = 979.3, 9e6, 0.3
    t = SeedTemplate.ellipsoid(9.04e-3, 4.66e-3, 4.06e-3, 5)
    sim = dem.Simulation(gravity=(0, 0, 0), threads=1)
    s = sim.add_material("seed", density=rho, shear_modulus=G, poisson=nu)
    sim.add_clumps(t, s, [[0, 0, 0]])
    mass, com, inertia = t.mass_properties(rho)
    r = t.sphere_radii
    tr = math.pi * r * math.sqrt(rho / G) / (0.1631 * nu + 0.8766)      # SPEC, each member
    arm = np.linalg.norm(t.sphere_centers - com, axis=1) + r
    m_c = 1.0 / (1.0 / mass + arm ** 2 / np.linalg.eigvalsh(inertia).min())
    m_s = rho * 4.0 / 3.0 * math.pi * r ** 3 / 3.5
    expected = float(np.min(tr * np.maximum(np.sqrt(m_c / m_s), 1.0)))
    assert sim.step_limit() == pytest.approx(expected, rel=1e-12)
    assert sim.rayleigh_time() == pytest.approx(tr.min(), rel=1e-12)
    ratio = sim.step_limit() / sim.rayleigh_time()
    assert ratio == pytest.approx(1.81, abs=0.01)
    assert int(np.argmin(tr * np.maximum(np.sqrt(m_c / m_s), 1.0))) in (0, r.size - 1)
    assert sim.set_time_step(1.2) == pytest.approx(1.2 * sim.rayleigh_time())
    with pytest.raises(dem.DemInputError, match=r"must be in \(0, 1\.81"):
        sim.set_time_step(2.0)
    with pytest.raises(dem.DemInputError, match="above the stability limit"):
        sim.set_time_step(seconds=1.01 * sim.step_limit())
    # a free sphere of the seed's smallest member radius: its own Rayleigh time again
    sim.add_spheres(s, [[0.02, 0, 0]], r.min())
    assert sim.step_limit() == sim.rayleigh_time()
    with pytest.raises(dem.DemInputError, match=r"must be in \(0, 1\]"):
        sim.set_time_step(1.2)


def test_the_seed_box_takes_its_long_step_only_with_the_seed_checked_above():
    """The seed box's default step (dem/labtests/seed_box.py) is long for the 5-sphere seed,
    the one the impact test above checks at that fraction, and 40 % for any other."""
    from dem.labtests import SeedBox, seed_box

    assert seed_box.LONG_STEP_FRACTION in [f for f, _, _ in SEED_IMPACT_CASES]
    assert seed_box.SHORT_STEP_FRACTION in [f for f, _, _ in SEED_IMPACT_CASES]
    assert SeedBox().settings["time_step_fraction"] == seed_box.LONG_STEP_FRACTION
    assert SeedBox().settings["n_spheres"] == seed_box.LONG_STEP_SPHERES == 5
    for n in (1, 2, 4, 7, 10):
        assert SeedBox(n_spheres=n).settings["time_step_fraction"] == seed_box.SHORT_STEP_FRACTION
    assert SeedBox(n_spheres=10, time_step_fraction=0.8).settings["time_step_fraction"] == 0.8
    assert SeedBox(time_step_fraction=0.4).settings["time_step_fraction"] == 0.4
    assert SeedBox(fidelity="reduced").settings["time_step_fraction"] == 0.3


@pytest.mark.parametrize("theta_deg,moves", [(20.0, False), (35.0, True)])
def test_seed_on_incline_holds_below_friction_angle_and_slides_above(theta_deg, moves):
    """mu = 0.5 (friction angle 26.6 deg), rolling friction 0.05; the seed lies with its
    length down the slope (the plane is z = 0, gravity tilted by theta).  Without rolling
    friction a line of spheres, round in cross-section, rocks about its length forever."""
    mu, mu_r, g = 0.5, 0.05, 9.81
    th = math.radians(theta_deg)
    grav = (g * math.sin(th), 0.0, -g * math.cos(th))      # downhill is +x
    sim, m = _sim(gravity=grav, restitution=0.2, friction=mu, rolling_friction=mu_r)
    sim.add_wall(dem.Plane(point=(0, 0, 0), normal=(0, 0, 1)), m)
    t = SeedTemplate.ellipsoid(L, W, T, 5)
    low = (t.sphere_radii - t.sphere_centers[:, 2]).max()
    sim.add_clumps(t, m, positions=[[0, 0, low + 1e-6]])
    sim.set_time_step(0.2)
    # let it come to rest on the plane with gravity normal to it, then tilt
    sim.gravity = np.array([0.0, 0.0, -g])
    sim.run(0.15)
    x0 = sim.clump_positions[0].copy()
    sim.gravity = np.array(grav)
    sim.run(0.05)
    x1, v1 = sim.clump_positions[0].copy(), sim.clump_velocities[0, 0]
    sim.run(0.1)
    x2, v2 = sim.clump_positions[0], sim.clump_velocities[0, 0]
    if moves:
        a = (v2 - v1) / 0.1
        assert a == pytest.approx(g * (math.sin(th) - mu * math.cos(th)), rel=0.05)
    else:
        assert abs(x2[0] - x0[0]) < 5e-6                    # < 5 um after 0.15 s
    # a sphere with no rolling resistance rolls down the same 20 deg slope
    if not moves:
        sim2, m2 = _sim(gravity=grav, restitution=0.2, friction=mu, rolling_friction=mu_r)
        sim2.add_wall(dem.Plane(point=(0, 0, 0), normal=(0, 0, 1)), m2)
        sim2.add_spheres(m2, positions=[[0, 0, 2.4e-3]], radii=2.4e-3)
        sim2.set_time_step(0.2)
        sim2.run(0.15)
        # rolling: 5/7 g (sin(theta) - mu_r cos(theta)) t^2 / 2 = 0.023 m
        assert sim2.positions[0, 0] > 0.015


@pytest.mark.parametrize("kwargs,match", [
    (dict(length=-1e-3, width=1e-3, thickness=1e-3, n_spheres=5), "length"),
    (dict(length=5e-3, width=6e-3, thickness=1e-3, n_spheres=5), "longest"),
    (dict(length=5e-3, width=4e-3, thickness=3e-3, n_spheres=0), "n_spheres"),
    (dict(length=5e-3, width=4e-3, thickness=3e-3, n_spheres=2.5), "n_spheres"),
])
def test_bad_template_input_is_named(kwargs, match):
    with pytest.raises(dem.DemInputError, match=match):
        SeedTemplate.ellipsoid(**kwargs)


def test_bad_clump_and_distribution_input_is_named():
    with pytest.raises(dem.DemInputError, match="connected"):
        SeedTemplate([[0, 0, 0], [1e-2, 0, 0]], [1e-3, 1e-3])
    with pytest.raises(dem.DemInputError, match="radii"):
        SeedTemplate([[0, 0, 0]], [-1e-3])
    with pytest.raises(dem.DemInputError, match="sd_volume"):
        dem.factory.seed_scales(10, 75e-9, -1e-9, seed=1)
    with pytest.raises(dem.DemInputError, match="truncat"):
        dem.factory.seed_scales(10, 75e-9, 40e-9, seed=1, truncate=3.0)
    sim, m = _sim()
    t = SeedTemplate.ellipsoid(L, W, T, 2)
    with pytest.raises(dem.DemInputError, match="scales"):
        sim.add_clumps(t, m, positions=[[0, 0, 0]], scales=[-1.0])
    with pytest.raises(dem.DemInputError, match="orientations"):
        sim.add_clumps(t, m, positions=[[0, 0, 0]], orientations=[[0, 0, 0, 0]])
    sim.add_clumps(t, m, positions=[[0, 0, 0]])
    with pytest.raises(dem.DemInputError, match="clump_positions"):
        p = np.array(sim.positions)
        p[0, 0] += 1e-3
        sim.positions = p


def test_seed_volumes_follow_the_truncated_normal():
    s = dem.factory.seed_scales(20000, 75.13e-9, 9.56e-9, seed=3, truncate=3.0)
    v = 75.13e-9 * s ** 3
    from scipy.stats import truncnorm
    assert v.mean() == pytest.approx(75.13e-9, rel=2e-3)
    assert v.std() == pytest.approx(truncnorm.std(-3, 3, scale=9.56e-9), rel=2e-2)
    assert v.min() >= 75.13e-9 - 3 * 9.56e-9 and v.max() <= 75.13e-9 + 3 * 9.56e-9
    assert np.array_equal(s, dem.factory.seed_scales(20000, 75.13e-9, 9.56e-9, seed=3))


def test_clumps_in_a_pile_rest_and_scale():
    """Scaled, randomly oriented clumps poured into a box settle (kinetic-energy
    criterion), members never pair with their own clump, masses scale as s^3."""
    sim, m = _sim(gravity=(0, 0, -9.81), restitution=0.3, friction=0.5, rolling_friction=0.05)
    t = SeedTemplate.ellipsoid(L, W, T, 5)
    n = 30
    S = dem.factory.seed_scales(n, 75.13e-9, 9.56e-9, seed=2)
    P = dem.factory.random_in_box(n, S * t.bounding_radius, (-0.015, -0.015, 0.0),
                                  (0.015, 0.015, 0.12), seed=2)
    Q = dem.factory.random_orientations(n, seed=2)
    sim.add_clumps(t, m, positions=P, orientations=Q, scales=S)
    for p, nrm in (((0, 0, 0), (0, 0, 1)), ((-0.015, 0, 0), (1, 0, 0)), ((0.015, 0, 0), (-1, 0, 0)),
                   ((0, -0.015, 0), (0, 1, 0)), ((0, 0.015, 0), (0, -1, 0))):
        sim.add_wall(dem.Plane(point=p, normal=nrm), m)
    m1 = t.mass_properties(1000.0)[0]
    assert np.allclose(sim.clump_masses, m1 * S ** 3)
    assert np.allclose(dem.factory.random_orientations(n, seed=2), sim.clump_orientations, atol=1e-12)
    sim.set_time_step(0.25)
    assert sim.run_until_settled(max_time=1.5)
    assert sim.clump_positions[:, 2].max() < 0.04
    body = sim.sphere_clumps
    for i in range(sim.n_particles):
        row = sim._nbr[sim._start[i]:sim._start[i + 1]]
        assert not np.any(body[row] == body[i])


def test_snapshot_keeps_the_clumps(tmp_path):
    from dem.io import read_snapshot
    sim, m = _sim()
    t = SeedTemplate.ellipsoid(L, W, T, 3)
    q = dem.factory.random_orientations(2, seed=5)
    sim.add_clumps(t, m, positions=[[0, 0, 0], [0.02, 0, 0]], orientations=q)
    sim.add_spheres(m, positions=[[0, 0.02, 0]], radii=1e-3)
    sim.save_snapshot(tmp_path / "s.h5")
    snap = read_snapshot(tmp_path / "s.h5")
    assert np.array_equal(snap["clump"], [0, 0, 0, 1, 1, 1, -1])
    assert np.allclose(snap["orientations"][3], q[1]) and np.allclose(snap["orientations"][6], [1, 0, 0, 0])
    assert np.allclose(snap["clumps"]["positions"], [[0, 0, 0], [0.02, 0, 0]])


ROD_R = 2.0e-3
ROD = SeedTemplate([[-2 * ROD_R, 0, 0], [0, 0, 0], [2 * ROD_R, 0, 0]], [ROD_R] * 3)


def test_rolling_friction_lever_of_a_clump_is_measured_from_its_centre_of_mass():
    """SPEC's rolling friction (type A): tau_i = -mu_r F_n R_i w_i/|w_i|, R_i the distance
    from the particle's centre of mass to the contact point; a multi-sphere seed is one
    particle.  A rod of three spheres spins about the vertical on a frictionless plane: each
    end contact resists with the lever sqrt((2r)^2 + r^2), the middle one with r, so the
    spin slows at mu_r (m g / 3) (2 sqrt(5) + 1) r / I_zz (1.82 times the rate with the
    members' own radii as levers)."""
    mu_r, g, w0 = 0.05, 9.81, 20.0
    sim = dem.Simulation(gravity=(0.0, 0.0, -g), threads=1)
    m = sim.add_material("m", density=1000.0, shear_modulus=1e7, poisson=0.3)
    sim.set_interaction(m, m, restitution=0.3, friction=0.0, rolling_friction=mu_r,
                        rolling_model="constant_torque")
    sim.add_wall(dem.Plane(point=(0, 0, 0), normal=(0, 0, 1)), m)
    sim.add_clumps(ROD, m, positions=[[0, 0, ROD_R]])
    sim.set_time_step(0.2)
    sim.run(0.05)                                   # come to rest on the plane
    sim.clump_angular_velocities = [[0.0, 0.0, w0]]
    t0 = sim.time
    sim.run(0.05)
    w1 = sim.clump_angular_velocities[0]
    mass = sim.clump_masses[0]
    i_zz = sorted(sim.clump_principal_inertia[0])[-1]     # a transverse axis of the rod
    alpha = mu_r * mass * g / 3.0 * (2.0 * math.sqrt(5.0) + 1.0) * ROD_R / i_zz
    assert (w0 - w1[2]) / (sim.time - t0) == pytest.approx(alpha, rel=0.01)
    assert abs(w1[0]) < 1e-6 * w0 and abs(w1[1]) < 1e-6 * w0


@pytest.mark.parametrize("theta_deg, held", [(4.0, True), (7.0, False)])
def test_type_a_rolling_friction_holds_a_rod_on_a_slope_below_its_angle(theta_deg, held):
    """The three-sphere rod lying across an incline (its axis horizontal) can only roll
    about its axis (friction 0.9: no slip).  Type A resists with mu_r F_n R_i at each member
    contact, R_i from the rod's centre of mass: sqrt(5) r at the ends, r in the middle, so
    the rod is held while tan(theta) <= mu_r (2 sqrt(5) + 1) / 3 (= 0.0912 for mu_r = 0.05:
    5.2 deg) and rolls above: the body-level form of the implicit law stops the rotation and
    does not reverse it."""
    mu_r, g = 0.05, 9.81
    th = math.radians(theta_deg)
    n = np.array([-math.sin(th), 0.0, math.cos(th)])
    down = np.array([-math.cos(th), 0.0, -math.sin(th)])
    sim = dem.Simulation(gravity=(0.0, 0.0, -g), threads=1)
    m = sim.add_material("m", density=1000.0, shear_modulus=1e7, poisson=0.3)
    sim.set_interaction(m, m, restitution=0.3, friction=0.9, rolling_friction=mu_r,
                        rolling_model="constant_torque")
    sim.add_wall(dem.Plane(point=(0, 0, 0), normal=n), m)
    # the rod's axis along y (across the slope): rotate the template's x axis onto y
    q = [math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)]
    sim.add_clumps(ROD, m, positions=[ROD_R * n * (1 - 1e-4)], orientations=[q])
    sim.set_time_step(0.2)
    sim.run(0.05)
    x1 = float(np.dot(sim.clump_positions[0], down))
    sim.run(0.2)
    x2 = float(np.dot(sim.clump_positions[0], down))
    v2 = float(np.dot(sim.clump_velocities[0], down))
    if held:
        assert abs(x2 - x1) < 1e-7 and abs(v2) < 1e-5
    else:
        assert x2 - x1 > 1e-3 and v2 > 0.01


FIXED_LEVER = 0.35e-3       # Study A's element radius, the fixed-lever law's use


@pytest.mark.parametrize("law", ["constant_torque", "constant_torque_member",
                                 "constant_torque_effective", "constant_torque_fixed"])
def test_rolling_torque_between_a_clump_member_and_a_sphere_uses_the_law_s_lever(law):
    """One step of a spinning rod pressed on two spheres, one under each end member (no
    gravity, no sliding friction; symmetric, so the rod does not tip): each end member's
    torque is -mu_r F_n^el L about the spin axis, L the law's lever: sqrt((2r)^2 + a^2) from
    the rod's centre of mass (type A as SPEC defines it), a = r - delta/2 from the member's
    own centre (0.45 of it), the contact's effective radius r/2, or the fixed lever given
    with the interaction; the spheres, not turning, get none."""
    mu_r, G, nu, delta0 = 0.05, 1e7, 0.3, 2e-5
    sim = dem.Simulation(gravity=(0.0, 0.0, 0.0), threads=1)
    m = sim.add_material("m", density=1000.0, shear_modulus=G, poisson=nu)
    sim.set_interaction(m, m, restitution=0.5, friction=0.0, rolling_friction=mu_r,
                        rolling_model=law, rolling_lever=FIXED_LEVER)
    sim.add_clumps(ROD, m, positions=[[0, 0, 0]], angular_velocities=[[0.0, 0.0, 10.0]])
    z = -(2 * ROD_R - delta0)
    sim.add_spheres(m, [[-2 * ROD_R, 0, z], [2 * ROD_R, 0, z]], ROD_R)
    sim.set_time_step(0.2)
    sim.run_steps(1)
    E = 2 * G * (1 + nu)
    e_eff = E / (2 * (1 - nu ** 2))
    P, tau = sim.positions, sim.torques
    for member, sphere in ((0, 3), (2, 4)):
        # the loads are those of the positions after the step (the pair moved apart a bit)
        delta = 2 * ROD_R - float(np.linalg.norm(P[member] - P[sphere]))
        f_el = 4.0 / 3.0 * e_eff * math.sqrt(ROD_R / 2) * delta ** 1.5
        lever = {"constant_torque": math.hypot(2 * ROD_R, ROD_R - delta / 2),
                 "constant_torque_member": ROD_R - delta / 2,
                 "constant_torque_effective": ROD_R / 2,
                 "constant_torque_fixed": FIXED_LEVER}[law]
        assert tau[member, 2] == pytest.approx(-mu_r * f_el * lever, rel=1e-6)
        assert np.abs(tau[member, :2]).max() < 1e-6 * abs(tau[member, 2])
        assert np.abs(tau[sphere]).max() == 0.0


@pytest.mark.parametrize("law, lever", [
    ("constant_torque", (2.0 * math.sqrt(5.0) + 1.0) / 3.0),
    ("constant_torque_member", 1.0),
    ("constant_torque_effective", 1.0),
    ("constant_torque_fixed", FIXED_LEVER / ROD_R)])
def test_rod_rolls_down_an_incline_at_the_closed_form_rate_of_its_lever(law, lever):
    """The three-sphere rod across a 10 deg incline rolls about its axis without slipping
    (friction 0.9).  Each member carries m g cos(theta) / 3 and type A resists with
    mu_r F_n L: L / r = (2 sqrt(5) + 1) / 3 on average from the centre of mass, 1 with the
    member's own lever or the effective radius (r for a wall), l_r / r with a fixed lever
    l_r.  With I = 3 (2/5) m r^2 about
    the axis, the centre accelerates at g (sin(theta) - mu_r cos(theta) L / r) / (7 / 5)."""
    mu_r, g, theta = 0.05, 9.81, math.radians(10.0)
    n = np.array([-math.sin(theta), 0.0, math.cos(theta)])
    down = np.array([-math.cos(theta), 0.0, -math.sin(theta)])
    sim = dem.Simulation(gravity=(0.0, 0.0, -g), threads=1)
    m = sim.add_material("m", density=1000.0, shear_modulus=1e8, poisson=0.3)
    sim.set_interaction(m, m, restitution=0.3, friction=0.9, rolling_friction=mu_r,
                        rolling_model=law, rolling_lever=FIXED_LEVER)
    sim.add_wall(dem.Plane(point=(0, 0, 0), normal=n), m)
    q = [math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)]    # rod axis along y
    sim.add_clumps(ROD, m, positions=[ROD_R * n * (1 - 1e-4)], orientations=[q])
    sim.set_time_step(0.2)
    sim.run(0.02)
    t1, v1 = sim.time, float(np.dot(sim.clump_velocities[0], down))
    sim.run(0.05)
    t2, v2 = sim.time, float(np.dot(sim.clump_velocities[0], down))
    expected = g * (math.sin(theta) - mu_r * math.cos(theta) * lever) / 1.4
    assert (v2 - v1) / (t2 - t1) == pytest.approx(expected, rel=0.02)


def test_fixed_lever_law_without_a_lever_is_refused_before_the_run():
    sim = dem.Simulation(gravity=(0.0, 0.0, -9.81), threads=1)
    m = sim.add_material("seed", density=1000.0, shear_modulus=1e7, poisson=0.3)
    w = sim.add_material("steel", density=7800.0, shear_modulus=7.9e10, poisson=0.3)
    sim.set_interaction(m, m, restitution=0.3, friction=0.5, rolling_friction=0.05,
                        rolling_model="constant_torque_fixed", rolling_lever=FIXED_LEVER)
    sim.set_interaction(m, w, restitution=0.3, friction=0.5, rolling_friction=0.05)
    sim.add_wall(dem.Plane(point=(0, 0, 0), normal=(0, 0, 1)), w)
    sim.add_clumps(ROD, m, positions=[[0, 0, ROD_R]])
    with pytest.raises(dem.DemInputError, match="rolling_lever > 0.*seed-steel"):
        sim.run_steps(1)
