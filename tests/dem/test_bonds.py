"""Parallel bonds (dem/kernels/bonds.py) against analytic answers, and the bonded-seed builder.

Every bond test runs through dem.Simulation.  Where a motion is prescribed, the spheres are
"grips" of density 1e12 kg/m^3: the bond's load changes their velocity by less than 1e-4 of
the prescribed one during the test (checked), so the relative motion is the one prescribed.
"""
import math

import numpy as np
import pytest

import dem
from dem.bonded import (
    BondedSeed,
    Ellipsoid,
    MeshShape,
    build_bonded_seed,
    critical_time_step,
    pack_spheres,
)

R = 1.0e-3                 # sphere radius, m
GRIP = 1.0e12              # density of a grip, kg/m^3
AREA = math.pi * R ** 2    # bond area with R_B = R
POLAR = 0.5 * math.pi * R ** 4


def _pair(velocities=None, omegas=None, gap=0.02, density=GRIP, restitution=0.5, friction=0.3,
          d0=None, **bond):
    sim = dem.Simulation(gravity=(0.0, 0.0, 0.0), threads=1)
    m = sim.add_material("m", density=density, shear_modulus=1.0e7, poisson=0.3)
    sim.set_interaction(m, m, restitution=restitution, friction=friction)
    d0 = 2.0 * R * (1.0 + gap) if d0 is None else d0
    sim.add_spheres(m, [[0.0, 0.0, 0.0], [d0, 0.0, 0.0]], R, velocities=velocities,
                    angular_velocities=omegas)
    par = dict(normal_stiffness=1.0e9, shear_stiffness=1.0e9, normal_strength=1.0e12,
               shear_strength=1.0e12, radius=R)
    par.update(bond)
    sim.add_bond(0, 1, **par)
    return sim, d0


def _run_until_broken(sim, chunk, max_steps, record):
    rows = []
    done = 0
    while sim.n_bonds and done < max_steps:
        rows.append(record(sim))
        sim.run_steps(chunk)
        done += chunk
    return np.array(rows)


# ---------------------------------------------------------------------------- breakage
def test_tension_breaks_at_critical_normal_stress_and_slope_is_sn_a():
    v = 0.1                      # m/s relative
    sn, sigma_c = 1.0e9, 1.0e6   # break at an extension of sigma_c / S_n = 1 mm
    sim, d0 = _pair(velocities=[[-v / 2, 0, 0], [v / 2, 0, 0]], normal_stiffness=sn,
                    normal_strength=sigma_c)
    sim.set_time_step(seconds=1.0e-6)
    # extension from the positions, force from the sphere's total load (not the bond state)
    rows = _run_until_broken(sim, 20, 30000, lambda s: (s.positions[1, 0] - s.positions[0, 0] - d0,
                                                        -s.forces[1, 0], s.velocities[1, 0]))
    assert sim.n_bonds == 0 and sim.bonds["state"][0] == 1          # broken in tension
    t_pred = sigma_c / (sn * v)
    assert sim.bonds["broken_at"][0] == pytest.approx(t_pred, rel=0.01)
    ext, f, vel = rows[1:].T
    assert np.max(np.abs(vel - v / 2)) < 1e-4 * v                   # the motion is prescribed
    slope = np.polyfit(ext, f, 1)[0]
    assert slope == pytest.approx(sn * AREA, rel=0.01)
    assert f.max() / AREA == pytest.approx(sigma_c, rel=0.01)
    assert f.max() / AREA <= sigma_c * (1 + 1e-9)
    # broken and apart: no load is left
    sim.run_steps(5)
    assert np.abs(sim.forces).max() == 0.0


def test_shear_breaks_at_critical_shear_stress():
    v = 0.01
    st, tau_c = 1.0e9, 1.0e5      # break at a shear displacement of 0.1 mm (3 deg of turn)
    sim, d0 = _pair(velocities=[[0, 0, 0], [0, v, 0]], shear_stiffness=st, shear_strength=tau_c,
                    normal_strength=1.0e9)
    sim.set_time_step(seconds=1.0e-6)
    rows = _run_until_broken(sim, 20, 30000, lambda s: np.linalg.norm(s.bonds["shear_force"][0]))
    assert sim.n_bonds == 0 and sim.bonds["state"][0] == 2          # broken in shear
    assert sim.bonds["broken_at"][0] == pytest.approx(tau_c / (st * v), rel=0.01)
    assert rows.max() / AREA == pytest.approx(tau_c, rel=0.01)


@pytest.mark.parametrize("mode", ["bending", "twisting"])
def test_moments_break_at_critical_stress(mode):
    """Opposite spins of two equal spheres: about an axis normal to the bond the bending
    moment S_n (J/2) theta gives a tensile stress 2 M R/J = S_n R theta; about the bond's
    axis the twisting moment S_t J phi gives a shear stress S_t R phi."""
    w = 10.0                                   # rad/s relative
    axis = np.array([0, 0, 1.0]) if mode == "bending" else np.array([1.0, 0, 0])
    sn = st = 1.0e9
    crit = 1.0e5
    bond = dict(normal_strength=crit, shear_strength=1e12) if mode == "bending" else \
        dict(normal_strength=1e12, shear_strength=crit)
    sim, _ = _pair(omegas=[-0.5 * w * axis, 0.5 * w * axis], normal_stiffness=sn,
                   shear_stiffness=st, **bond)
    sim.set_time_step(seconds=1.0e-6)
    _run_until_broken(sim, 20, 30000, lambda s: 0.0)
    angle = crit / ((sn if mode == "bending" else st) * R)
    assert sim.bonds["broken_at"][0] == pytest.approx(angle / w, rel=0.01)
    assert sim.bonds["state"][0] == (1 if mode == "bending" else 2)


def test_bond_acts_beside_the_hertz_contact_which_remains_after_breakage():
    """Two overlapping spheres bonded (stress-free at formation) and pressed together: the
    load is Hertz (4/3 E* sqrt(R*) delta^1.5) plus S_n A times the approach; after a shear
    break only Hertz-Mindlin is left."""
    v = 0.01
    delta0 = 0.01 * R
    sn = 1.0e9
    sim, d0 = _pair(velocities=[[0, 0, 0], [-v, 0, 0]], d0=2 * R - delta0, normal_stiffness=sn,
                    restitution=1.0, friction=0.0, shear_strength=1.0e4)
    sim.set_time_step(seconds=1.0e-6)
    e_star = 2.0e7 * 1.3 / (2 * (1 - 0.3 ** 2))
    for n in (1, 999):
        sim.run_steps(n)
        delta = 2 * R - (sim.positions[1, 0] - sim.positions[0, 0])
        hertz = 4 / 3 * e_star * math.sqrt(R / 2) * delta ** 1.5
        assert sim.forces[1, 0] == pytest.approx(hertz + sn * AREA * (delta - delta0), rel=1e-6)
    assert sn * AREA * (delta - delta0) > 0.3 * hertz           # both matter
    # break it in shear (tau_c / S_t = 10 um of sliding): the Hertz contact stays
    sim.velocities = [[0, 0, 0], [0, 0.05, 0]]
    sim.run_steps(400)
    assert sim.n_bonds == 0 and sim.bonds["state"][0] == 2
    delta = 2 * R - np.linalg.norm(sim.positions[1] - sim.positions[0])
    assert np.linalg.norm(sim.forces[1]) == pytest.approx(4 / 3 * e_star * math.sqrt(R / 2) * delta ** 1.5,
                                                          rel=2e-3)


# ---------------------------------------------------------------------------- beam
def test_cantilever_deflects_as_euler_bernoulli():
    """A chain of N + 1 spheres (spacing d, a 1 % gap: no Hertz contact between them), sphere
    0 a grip of density 1e16 (the clamp: it neither moves nor turns, checked), the tip pushed down slowly by a small
    frictionless plate.

    Each bond is a beam element of length d: its bending spring M = S_n (J/2) dtheta
    (I = J/2 = pi R_B^4/4) is EI/d of a continuum, so E = S_n d.  With the load F at the tip
    sphere (x = L = N d) the moment at bond k (at x = (k + 1/2) d) is F d (N - k - 1/2);
    summing the kinks dtheta_k = M_k/(S_n I) times their lever arms gives
        delta = F d^2/(S_n I) sum_k (N - k - 1/2)^2 = F d^2 (N^3/3 - N/12) / (S_n I)
    against Euler-Bernoulli F L^3/(3 E I) = F d^2 N^3/(3 S_n I): the chain is 1 - 1/(4N^2)
    of it (midpoint rule).  The shear springs add N F/(S_t A) (every bond carries F).
    Compared time-averaged over a hold of many periods of the fundamental mode.
    """
    N = 10
    d = 2.02 * R
    sn, st = 1.0e9, 0.5e9
    sim = dem.Simulation(gravity=(0, 0, 0), threads=1)
    grip = sim.add_material("grip", density=1e4 * GRIP, shear_modulus=1e7, poisson=0.3)
    beam = sim.add_material("beam", density=1000.0, shear_modulus=1e7, poisson=0.3)
    for a in (grip, beam):
        for b in (grip, beam):
            sim.set_interaction(a, b, restitution=0.3, friction=0.0)
    sim.add_spheres(grip, [[0, 0, 0]], R)
    sim.add_spheres(beam, [[k * d, 0, 0] for k in range(1, N + 1)], R)
    sim.add_bond(np.arange(N), np.arange(1, N + 1), normal_stiffness=sn, shear_stiffness=st,
                 normal_strength=1e12, shear_strength=1e12, radius=R)
    L = N * d
    inertia = math.pi * R ** 4 / 4
    k_eb = 3 * sn * d * inertia / L ** 3
    target = 2e-3 * L                              # tip deflection, 0.2 % of the span
    plate = sim.add_wall(dem.Rectangle(center=(L, 0, R), normal=(0, 0, 1), length_u=1.5 * R,
                                       length_v=1.5 * R), beam, name="plate")
    dt = sim.set_time_step(0.2)
    w1 = 1.875 ** 2 * math.sqrt(sn * d * inertia / (sim.masses[1] / d * L ** 4))
    period = 2 * math.pi / w1
    t_push = 20 * period
    # a smooth push: the plate's speed follows (1 - cos) over t_push, in 40 steps
    nseg = 40
    for s in range(nseg):
        tm = (s + 0.5) / nseg * t_push
        plate.set_velocity((0, 0, -target / t_push * (1 - math.cos(2 * math.pi * tm / t_push))),
                           start=s / nseg * t_push)
    plate.set_velocity((0, 0, 0), start=t_push)
    sim.run(t_push + 2 * period)
    z0 = 0.0
    fs, ds = [], []
    n_hold = int(round(20 * period / dt))
    chunk = max(1, n_hold // 2000)
    for _ in range(n_hold // chunk):
        sim.run_steps(chunk)
        fs.append(plate.force[2])
        ds.append(z0 - sim.positions[N, 2])
    f, delta = float(np.mean(fs)), float(np.mean(ds))
    assert f > 0 and delta > 0.5 * target
    # the grip is a clamp: it moves and turns (angle < w t / 2 at most) by a negligible amount
    assert abs(sim.positions[0, 2]) < 1e-3 * delta
    assert np.abs(sim.angular_velocities[0]).max() * sim.time / 2 * L < 1e-3 * delta
    assert delta == pytest.approx(f / k_eb, rel=0.05)                 # Euler-Bernoulli
    discrete = f * d ** 2 * (N ** 3 / 3 - N / 12) / (sn * inertia) + N * f / (st * AREA)
    assert delta == pytest.approx(discrete, rel=0.01)                 # the chain, exactly


# ---------------------------------------------------------------------------- energy
def _oscillating_pair(motion, fraction, periods):
    """Two free spheres 2 % apart (the Hertz contact never acts), undamped bond.  axial:
    they oscillate along the bond; general: also a transverse velocity and spins, so the
    shear, twisting and bending springs work and the pair tumbles (about one turn in 200
    periods).  Returns energies, bond normal forces and gaps sampled every 7 steps."""
    rho = 1000.0
    m = rho * 4 / 3 * math.pi * R ** 3
    k = 1.0e9 * AREA
    w = math.sqrt(2 * k / m)
    amp = 1.0e-5                                   # of the gap 4e-5
    v = amp * w
    vel = [[-v / 2, 0, 0], [v / 2, 0, 0]]
    omg = None
    if motion == "general":
        vel = [[-v / 2, -0.025, 0], [v / 2, 0.025, 0.01]]
        omg = [[0, 0, 300.0], [150.0, -200.0, 0]]
    sim, d0 = _pair(velocities=vel, omegas=omg, density=rho, shear_stiffness=0.6e9)
    sim.set_time_step(seconds=fraction * sim.bond_critical_time_step())
    e0 = sim.kinetic_energy() + sim.bond_energy()
    n = int(periods * 2 * math.pi / w / sim.time_step)
    es, fn, gap = [], [], []
    for _ in range(n // 7):
        sim.run_steps(7)
        es.append(sim.kinetic_energy() + sim.bond_energy())
        fn.append(sim.bonds["normal_force"][0])
        gap.append(np.linalg.norm(sim.positions[1] - sim.positions[0]) - 2 * R)
    assert min(gap) > 0.0 and sim.n_pair_contacts == 0          # never in contact
    return np.array(es) / e0, np.array(fn), k * amp


def test_undamped_bonded_pair_oscillates_with_constant_amplitude():
    es, fn, f_amp = _oscillating_pair("axial", 0.02, 200)
    assert np.abs(es - 1).max() < 2e-3             # leapfrog's bounded fluctuation
    tenth = len(es) // 10
    assert es[-tenth:].mean() - es[:tenth].mean() == pytest.approx(0.0, abs=2e-5)   # no drift
    assert np.abs(fn[-tenth:]).max() == pytest.approx(np.abs(fn[:tenth]).max(), rel=2e-3)
    assert np.abs(fn).max() == pytest.approx(f_amp, rel=0.01)


def test_tumbling_bonded_pair_creates_no_energy_beyond_the_step_error():
    """In 3-D motion the incremental law's energy error is of second order in the step
    (the pair turns by Omega dt per step): below 1e-3 over a full turn at 2 % of the
    critical step, and four times smaller at half that step."""
    drift = {}
    for f in (0.02, 0.01):
        es, fn, _ = _oscillating_pair("general", f, 200)
        tenth = len(es) // 10
        drift[f] = es[-tenth:].mean() - es[:tenth].mean()
        assert np.abs(es - 1).max() < 2e-3
    assert abs(drift[0.02]) < 1e-3
    assert abs(drift[0.01]) < 0.35 * abs(drift[0.02])


def test_bond_damping_is_a_damped_oscillator():
    """Released along the bond with relative speed v0, the pair's separation is that of a
    damped oscillator: x = v0/w_d exp(-zeta w t) sin(w_d t), energy mu xdot^2/2 + k x^2/2."""
    rho, zeta, v0 = 1000.0, 0.1, 0.4
    sim, _ = _pair(velocities=[[-v0 / 2, 0, 0], [v0 / 2, 0, 0]], density=rho, damping=zeta)
    sim.set_time_step(seconds=0.01 * sim.bond_critical_time_step())
    m = rho * 4 / 3 * math.pi * R ** 3
    mu, k = m / 2, 1e9 * AREA
    w = math.sqrt(k / mu)
    wd = w * math.sqrt(1 - zeta ** 2)
    for t_end in (0.3, 1.1, 2.6):                     # in undamped periods
        sim.run(t_end * 2 * math.pi / w - sim.time)
        t = sim.time
        x = v0 / wd * math.exp(-zeta * w * t) * math.sin(wd * t)
        xd = v0 * math.exp(-zeta * w * t) * (math.cos(wd * t) - zeta * w / wd * math.sin(wd * t))
        assert sim.kinetic_energy() + sim.bond_energy() == pytest.approx(
            0.5 * mu * xd ** 2 + 0.5 * k * x ** 2, rel=0.01)


# ---------------------------------------------------------------------------- time step
def test_time_step_check_includes_the_bonds():
    sim, _ = _pair(density=1000.0)
    tc = sim.bond_critical_time_step()
    assert math.isfinite(tc) and tc > 0
    dt = sim.set_time_step(0.2)
    assert dt <= 0.5 * tc * (1 + 1e-12)
    with pytest.raises(dem.DemInputError, match="critical step of the bonds"):
        sim.set_time_step(seconds=1.01 * tc)
    # the estimate tracks the stiffness: four times stiffer, half the step
    sim2, _ = _pair(density=1000.0, normal_stiffness=4e9, shear_stiffness=4e9)
    assert sim2.bond_critical_time_step() == pytest.approx(0.5 * tc, rel=1e-9)


def test_critical_step_estimate_is_the_stability_limit_of_a_bonded_seed():
    """A bonded fcc fill of small elements, jiggled: stable at the estimated critical step,
    blown up at 1.5 times it (measured limit on Study A's seed: between 1.1 and 1.3)."""
    bs = build_bonded_seed(Ellipsoid(4e-3, 3e-3, 3e-3), 0.35e-3, "fcc")
    out = {}
    for f in (1.0, 1.5):
        sim = dem.Simulation(gravity=(0, 0, 0), threads=1)
        m = sim.add_material("m", density=1290.0, shear_modulus=1.32e7, poisson=0.19)
        sim.set_interaction(m, m, restitution=0.9, friction=0.3)
        rng = np.random.default_rng(3)
        sim.add_spheres(m, bs.centres * 1.001, bs.radius,
                        velocities=1e-4 * rng.standard_normal((bs.n_elements, 3)),
                        angular_velocities=0.3 * rng.standard_normal((bs.n_elements, 3)))
        sim.add_bond(bs.pairs[:, 0], bs.pairs[:, 1], normal_stiffness=1.25e9,
                     shear_stiffness=7.57e8, normal_strength=1e12, shear_strength=1e12,
                     radius=0.727e-3)
        tc = sim.bond_critical_time_step()
        e0 = sim.kinetic_energy()
        sim._dt = f * tc                    # past the check on purpose
        sim.bond_critical_time_step = lambda: math.inf
        try:
            sim.run_steps(1500)
            out[f] = (sim.kinetic_energy() + sim.bond_energy()) / e0
        except FloatingPointError:
            out[f] = math.inf
    assert out[1.0] < 1.5
    assert out[1.5] > 1e3


def test_critical_step_of_one_spring_to_a_wall():
    """A sphere on a normal spring to a wall (J = -1): omega^2 = k/m and the exact limit is
    2 sqrt(m/k); the estimate's factor 2 (for a neighbour moving opposite) makes it
    conservative here: 2 sqrt(m/(2k))."""
    m, k = 2.0e-6, 500.0
    tc = critical_time_step([m], [0.4 * m * R ** 2], [[0, 0, 0]], [R], [0], [-1], [k], [0.0],
                            [0.0], [0.0])
    assert tc == pytest.approx(2 * math.sqrt(m / (2 * k)), rel=1e-12)


# ---------------------------------------------------------------------------- input
@pytest.mark.parametrize("key,value,match", [
    ("normal_stiffness", -1e9, "normal_stiffness"),
    ("shear_stiffness", 0.0, "shear_stiffness"),
    ("normal_strength", 0.0, "normal_strength"),
    ("shear_strength", -3e6, "shear_strength"),
    ("radius", 0.0, "radius"),
    ("radius", float("nan"), "radius"),
    ("damping", 1.5, "damping"),
    ("normal_stiffness", "stiff", "normal_stiffness"),
])
def test_bad_bond_input_is_refused(key, value, match):
    sim, _ = _pair()
    par = dict(normal_stiffness=1e9, shear_stiffness=1e9, normal_strength=1e6,
               shear_strength=1e6, radius=R)
    par[key] = value
    with pytest.raises(dem.DemInputError, match=match):
        sim.add_bond(0, 1, **par)
    with pytest.raises(dem.DemInputError, match=match):
        sim.bond_elements_within(3 * R, **par)
    with pytest.raises(dem.DemInputError, match="different spheres"):
        sim.add_bond(0, 0, 1e9, 1e9, 1e6, 1e6, R)
    with pytest.raises(dem.DemInputError, match="formation distance"):
        sim.bond_elements_within(-1.0, 1e9, 1e9, 1e6, 1e6, R)


def test_bond_elements_within_pairs_once():
    s = 1.0e-3
    g = np.arange(3) * s
    P = np.array([[x, y, z] for x in g for y in g for z in g])
    sim = dem.Simulation(gravity=(0, 0, 0), threads=1)
    m = sim.add_material("m", density=1000.0, shear_modulus=1e7, poisson=0.3)
    sim.set_interaction(m, m, restitution=0.5, friction=0.3)
    sim.add_spheres(m, P, 0.45 * s)
    par = (1e9, 1e9, 1e6, 1e6, 0.3 * s)
    assert sim.bond_elements_within(1.05 * s, *par) == 54          # 3 x 3 x 2 per axis
    assert sim.bond_elements_within(1.05 * s, *par) == 0           # no second bond
    d = np.linalg.norm(P[:, None] - P[None], axis=2)
    n_diag = int(((d > 1.05 * s) & (d < 1.5 * s)).sum() // 2)       # face diagonals
    assert sim.bond_elements_within(1.5 * s, *par) == n_diag
    assert sim.n_bonds == sim.n_bonds_total == 54 + n_diag
    assert sim.bond_energy() == 0.0


# ---------------------------------------------------------------------------- builder
@pytest.mark.parametrize("packing", ["fcc", "hcp"])
def test_lattice_fill_is_close_packed(packing):
    r = 0.25e-3
    shape = Ellipsoid(12e-3, 10e-3, 10e-3)
    bs = build_bonded_seed(shape, r, packing)
    # interior: 12 touching neighbours each; bulk density sqrt(2)/(2r)^3 per volume
    deg = np.bincount(bs.pairs.ravel(), minlength=bs.n_elements)
    assert deg.max() == 12 and np.median(deg) == 12
    d = np.linalg.norm(bs.centres[bs.pairs[:, 0]] - bs.centres[bs.pairs[:, 1]], axis=1)
    assert np.allclose(d, 2 * r, rtol=1e-9)
    assert bs.n_elements == pytest.approx(math.sqrt(2) / (2 * r) ** 3 * shape.volume, rel=0.03)
    assert np.all(shape.contains(bs.centres))
    # density compensation keeps the seed's mass (shape volume x 954)
    assert bs.mass == pytest.approx(954.0 * shape.volume, rel=1e-12)
    assert bs.extents == pytest.approx([12e-3, 10e-3, 10e-3], rel=0.06)


def test_study_a_seed_count():
    """Study A: 440 elements of 0.35 mm filling the 9.32 x 5.00 x 4.57 mm seed.  The fcc fill
    of that ellipsoid (centres inside) has 459: within 5 % of the source's count."""
    bs = build_bonded_seed(Ellipsoid(9.32e-3, 5.00e-3, 4.57e-3), 0.35e-3, "fcc")
    assert bs.n_elements == pytest.approx(440, rel=0.05)
    assert bs.info["unbonded_elements"] == 0
    whole = pack_spheres(Ellipsoid(9.32e-3, 5.00e-3, 4.57e-3), 0.35e-3, "fcc", inside="whole")
    e = Ellipsoid(9.32e-3, 5.00e-3, 4.57e-3)
    assert np.all(e.depth(whole) >= 0.35e-3 * (1 - 1e-9))
    assert whole.shape[0] < bs.n_elements


def test_random_packing_is_reproducible_and_overlap_free():
    shape = Ellipsoid(8e-3, 6e-3, 6e-3)
    a = pack_spheres(shape, 0.4e-3, "random", seed=5)
    b = pack_spheres(shape, 0.4e-3, "random", seed=5)
    c = pack_spheres(shape, 0.4e-3, "random", seed=6)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    from scipy.spatial import cKDTree
    assert cKDTree(a).query_pairs(2 * 0.4e-3 * (1 - 0.01)) == set()
    assert np.all(shape.contains(a))
    # dense, not dilute: inside, an element has about 6 neighbours within 5 % (random close
    # packing); fewer at the surface
    near = cKDTree(a).query_pairs(2 * 0.4e-3 * 1.05, output_type="ndarray")
    deg = np.bincount(near.ravel(), minlength=a.shape[0])
    inner = shape.depth(a) > 2.5 * 0.4e-3
    assert inner.sum() > 30 and deg[inner].mean() > 5.0


def _ellipsoid_mesh(a, b, c, n=32):
    """A closed triangulated ellipsoid (UV sphere with poles)."""
    th = np.linspace(0, math.pi, n + 1)
    ph = np.linspace(0, 2 * math.pi, 2 * n + 1)[:-1]
    pts = lambda t, p: np.array([a * math.sin(t) * math.cos(p), b * math.sin(t) * math.sin(p),  # noqa: E731
                                 c * math.cos(t)])
    tris = []
    for i in range(n):
        for j in range(2 * n):
            p00, p01 = pts(th[i], ph[j]), pts(th[i], ph[(j + 1) % (2 * n)])
            p10, p11 = pts(th[i + 1], ph[j]), pts(th[i + 1], ph[(j + 1) % (2 * n)])
            if i > 0:
                tris.append([p00, p10, p01])
            if i < n - 1:
                tris.append([p01, p10, p11])
    return np.array(tris)


def test_stl_shape_matches_the_analytic_ellipsoid(tmp_path):
    ax = (9.32e-3, 5.00e-3, 4.57e-3)
    tri = _ellipsoid_mesh(*(0.5 * np.array(ax)) * 1e3)          # in mm
    path = tmp_path / "seed.stl"
    dem.write_stl_ascii(path, tri)
    mesh = MeshShape.from_stl(path, scale=1e-3)
    ell = Ellipsoid(*ax)
    assert mesh.volume == pytest.approx(ell.volume, rel=0.01)      # inscribed polyhedron
    rng = np.random.default_rng(0)
    p = (rng.random((4000, 3)) - 0.5) * np.array(ax) * 1.2
    far = np.abs(ell.depth(p)) > 0.05e-3                          # away from the facets
    assert np.array_equal(mesh.contains(p[far]), ell.contains(p[far]))
    bm = build_bonded_seed(mesh, 0.35e-3, "fcc")
    be = build_bonded_seed(ell, 0.35e-3, "fcc")
    assert bm.n_elements == pytest.approx(be.n_elements, rel=0.03)


def test_builder_refuses_bad_input(tmp_path):
    ell = Ellipsoid(9.32e-3, 5.00e-3, 4.57e-3)
    with pytest.raises(dem.DemInputError, match="cannot fill"):
        build_bonded_seed(ell, 2.5e-3, "fcc")
    with pytest.raises(dem.DemInputError, match="radius"):
        build_bonded_seed(ell, -1e-3, "fcc")
    with pytest.raises(dem.DemInputError, match="packing"):
        build_bonded_seed(ell, 0.35e-3, "cubic")
    with pytest.raises(dem.DemInputError, match="do not fit"):
        pack_spheres(ell, 0.35e-3, "random", n=1000)
    with pytest.raises(dem.DemInputError, match="forms no bond"):
        build_bonded_seed(ell, 0.35e-3, "fcc", formation_distance=0.5e-3)
    with pytest.raises(dem.DemInputError, match="length"):
        Ellipsoid(0.0, 5e-3, 4e-3)
    tri = _ellipsoid_mesh(4.0, 2.5, 2.0, n=8)
    with pytest.raises(dem.DemInputError, match="not closed"):
        MeshShape(tri[:-3])
    assert isinstance(build_bonded_seed(MeshShape(tri * 1e-3), 0.35e-3, "hcp"), BondedSeed)
