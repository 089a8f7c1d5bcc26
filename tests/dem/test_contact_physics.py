"""Contact laws against closed-form answers.

Hertz impact (elastic, e = 1): maximum overlap delta_max = (15 m* v^2 / (16 E* sqrt(R*)))^(2/5),
maximum force F_max = 4/3 E* sqrt(R*) delta_max^(3/2), contact duration
t_c = 2.9432 delta_max / v (K. L. Johnson, Contact Mechanics, CUP 1985, section 11.4,
eqs. 11.23-11.25; the coefficient 2.9432 = 2 * integral of the Hertz impact).
Restitution: rebound / impact speed = e with the damping of docs/sources.md.
Oblique impact in gross sliding: rigid-body Coulomb impact (Brach, Mechanical Impact
Dynamics, 1991; also Wu, Thornton & Li, Proc. R. Soc. A 465 (2009) 937):
dv_t = -mu (1 + e) |v_n|, dw = 5 mu (1 + e) |v_n| / (2 R), valid while sliding throughout.
"""
import math

import numpy as np
import pytest

import dem



def sphere_mass(density, radius):
    return density * 4.0 / 3.0 * math.pi * radius ** 3


def effective_modulus(shear_modulus, poisson):
    """E* of two bodies of the same material: E / (2 (1 - nu^2)), E = 2 G (1 + nu)."""
    e = 2.0 * shear_modulus * (1.0 + poisson)
    return e / (2.0 * (1.0 - poisson ** 2))

R = 5e-3
RHO = 1000.0
G = 1.0e7
NU = 0.3


def _impact(make_sim, target, v, restitution=1.0, fraction=0.01):
    """Head-on impact; record overlap, force and contact steps, step by step."""
    sim, m = make_sim(restitution=restitution, friction=0.0, density=RHO, shear_modulus=G,
                      poisson=NU)
    gap = 1e-5
    if target == "sphere":
        sim.add_spheres(m, positions=[[0, 0, R + gap], [0, 0, -R - gap]], radii=R,
                        velocities=[[0, 0, -v], [0, 0, v]])
    else:
        sim.add_spheres(m, positions=[[0, 0, R + gap]], radii=R, velocities=[[0, 0, -v]])
        wall = sim.add_wall(dem.Plane(point=(0, 0, 0), normal=(0, 0, 1)), m)
    dt = sim.set_time_step(fraction)
    dmax = fmax = 0.0
    steps_in_contact = 0
    for _ in range(20000):
        sim.run_steps(1)
        z = sim.positions[:, 2]
        overlap = (2 * R - (z[0] - z[1])) if target == "sphere" else R - z[0]
        force = abs(sim.forces[0, 2]) if target == "sphere" else abs(wall.force[2])
        if overlap > 0:
            steps_in_contact += 1
            dmax = max(dmax, overlap)
            fmax = max(fmax, force)
        elif steps_in_contact:
            break
    return sim, dmax, fmax, steps_in_contact * dt


@pytest.mark.parametrize("target", ["sphere", "plane"])
def test_hertz_impact_overlap_force_duration(make_sim, target):
    v = 0.5
    sim, dmax, fmax, tc = _impact(make_sim, target, v)
    m = sphere_mass(RHO, R)
    if target == "sphere":
        m_eff, r_eff, v_rel = m / 2, R / 2, 2 * v
    else:   # the plane has the same material, infinite mass and radius
        m_eff, r_eff, v_rel = m, R, v
    e_eff = effective_modulus(G, NU)
    d_th = (15 * m_eff * v_rel ** 2 / (16 * e_eff * math.sqrt(r_eff))) ** 0.4
    f_th = 4 / 3 * e_eff * math.sqrt(r_eff) * d_th ** 1.5
    t_th = 2.9432 * d_th / v_rel
    assert dmax == pytest.approx(d_th, rel=0.02)
    assert fmax == pytest.approx(f_th, rel=0.02)
    assert tc == pytest.approx(t_th, rel=0.02)


@pytest.mark.parametrize("target", ["sphere", "plane"])
@pytest.mark.parametrize("e", [0.1, 0.5, 0.9])
def test_restitution_recovered(make_sim, target, e):
    v = 0.5
    sim, *_ = _impact(make_sim, target, v, restitution=e)
    rebound = sim.velocities[0, 2]
    assert rebound > 0
    assert rebound / v == pytest.approx(e, rel=0.02)


def test_oblique_impact_sliding_matches_coulomb_impact(make_sim):
    """The friction acts while the normal force pushes; the restitution damping pulls a little
    at the end of a contact (unclipped, as SPEC's law and LIGGGHTS), which adds about 3.4 %
    to the friction impulse at e = 0.5 and 0.1 % at e = 0.9: the check uses e = 0.9."""
    mu, e, vn, vt = 0.1, 0.9, 1.0, 2.0
    assert vt > 3.5 * mu * (1 + e) * vn          # gross sliding throughout (Brach)
    sim, m = make_sim(restitution=e, friction=mu, density=RHO, shear_modulus=1e9, poisson=NU)
    sim.add_spheres(m, positions=[[0, 0, R + 1e-6]], radii=R, velocities=[[vt, 0, -vn]])
    sim.add_wall(dem.Plane(point=(0, 0, 0), normal=(0, 0, 1)), m)
    sim.set_time_step(0.02)
    sim.run(1e-3)
    v = sim.velocities[0]
    w = sim.angular_velocities[0]
    e_meas = v[2] / vn                           # the normal rebound actually obtained
    assert e_meas == pytest.approx(e, rel=0.02)
    jt = mu * (1 + e_meas) * vn                  # tangential impulse per unit mass
    assert v[0] == pytest.approx(vt - jt, rel=0.03)
    assert w[1] == pytest.approx(5 * jt / (2 * R), rel=0.03)
    assert abs(v[1]) < 1e-9 and abs(w[0]) < 1e-6 and abs(w[2]) < 1e-6


def _incline_run(make_sim, theta_deg, mu, duration=0.1):
    """A sphere held from rolling (spin reset every step) on a plane tilted by theta."""
    th = math.radians(theta_deg)
    sim, m = make_sim(restitution=0.3, friction=mu, density=RHO, shear_modulus=1e8, poisson=NU,
                      gravity=(0, 0, -9.81))
    n = np.array([-math.sin(th), 0.0, math.cos(th)])
    sim.add_spheres(m, positions=[R * n * (1 - 1e-4)], radii=R)
    sim.add_wall(dem.Plane(point=(0, 0, 0), normal=n), m)
    dt = sim.set_time_step(0.2)
    down = np.array([-math.cos(th), 0.0, -math.sin(th)])    # unit vector down the slope
    for k in range(int(duration / dt)):
        sim.run_steps(1)
        sim.angular_velocities = np.zeros((1, 3))
    return sim, down, th


def test_sphere_held_from_rolling_sticks_below_friction_angle(make_sim):
    mu = 0.5                                      # friction angle 26.6 deg
    sim, down, th = _incline_run(make_sim, 20.0, mu)
    slide = np.dot(sim.positions[0], down)        # displacement down the slope, m
    assert abs(slide) < 1e-3 * R                  # only the elastic tangential spring yields
    assert np.linalg.norm(sim.velocities[0]) < 1e-3


def test_sphere_held_from_rolling_slides_above_friction_angle(make_sim):
    mu = 0.5
    sim, down, th = _incline_run(make_sim, 35.0, mu, duration=0.15)
    v_down = np.dot(sim.velocities[0], down)
    a_th = 9.81 * (math.sin(th) - mu * math.cos(th))
    # after the first contact transient, the speed grows at the Coulomb-sliding rate
    assert v_down == pytest.approx(a_th * sim.time, rel=0.03)


def test_rolling_friction_type_a_deceleration(make_sim):
    """A sphere rolling without slip on a plane under a constant rolling torque
    mu_r F_n R decelerates at a = mu_r g / (1 + I / (m R^2)) = 5/7 mu_r g."""
    mu_r = 0.1
    sim, m = make_sim(restitution=0.3, friction=0.8, rolling_friction=mu_r, density=RHO,
                      shear_modulus=1e9, poisson=NU, gravity=(0, 0, -9.81))
    v0 = 0.5
    sim.add_spheres(m, positions=[[0, 0, R * (1 - 1e-5)]], radii=R, velocities=[[v0, 0, 0]],
                    angular_velocities=[[0, v0 / R, 0]])
    sim.add_wall(dem.Plane(point=(0, 0, 0), normal=(0, 0, 1)), m)
    sim.set_time_step(0.2)
    sim.run(0.05)
    t1, v1 = sim.time, sim.velocities[0, 0]
    sim.run(0.2)
    t2, v2 = sim.time, sim.velocities[0, 0]
    decel = (v1 - v2) / (t2 - t1)
    assert decel == pytest.approx(5 / 7 * mu_r * 9.81, rel=0.02)
    assert sim.angular_velocities[0, 1] * R == pytest.approx(v2, rel=1e-3)   # still rolling


def _rolling_sphere_on_incline(make_sim, theta_deg, mu_r, v0=0.0):
    """A sphere on a plane tilted by theta about y (down the slope: -x), free to roll."""
    th = math.radians(theta_deg)
    sim, m = make_sim(restitution=0.3, friction=0.8, rolling_friction=mu_r, density=RHO,
                      shear_modulus=1e8, poisson=NU, gravity=(0, 0, -9.81))
    n = np.array([-math.sin(th), 0.0, math.cos(th)])
    down = np.array([-math.cos(th), 0.0, -math.sin(th)])
    # rolling without slip: v + w x (-R n) = 0
    sim.add_spheres(m, positions=[R * n * (1 - 1e-5)], radii=R, velocities=[v0 * down],
                    angular_velocities=[np.cross(n, v0 * down) / R])
    sim.add_wall(dem.Plane(point=(0, 0, 0), normal=n), m)
    sim.set_time_step(0.2)
    return sim, down, th


def test_rolling_friction_type_a_stops_a_rolling_sphere_and_holds_it(make_sim):
    """Type A is Coulomb friction on rolling: a sphere rolling on a plane at v0 stops after
    v0^2 / (2 a), a = 5/7 mu_r g, and then stays where it stopped (the torque is applied so
    that it stops the rotation and never reverses it; explicit, it flips every step)."""
    mu_r, v0 = 0.1, 0.05
    sim, down, th = _rolling_sphere_on_incline(make_sim, 0.0, mu_r, v0)
    t_stop = v0 / (5 / 7 * mu_r * 9.81)
    sim.run(1.5 * t_stop)
    x_rest = np.dot(sim.positions[0], down)
    assert x_rest == pytest.approx(v0 ** 2 / (2 * 5 / 7 * mu_r * 9.81), rel=0.02)
    assert np.linalg.norm(sim.velocities[0]) < 1e-5
    sim.run(0.2)
    assert abs(np.dot(sim.positions[0], down) - x_rest) < 1e-8
    assert np.linalg.norm(sim.angular_velocities[0]) * R < 1e-5


@pytest.mark.parametrize("theta_deg, held", [(4.0, True), (8.0, False)])
def test_rolling_friction_type_a_holds_a_sphere_on_a_slope_below_its_angle(make_sim, theta_deg,
                                                                           held):
    """A sphere that cannot slip (friction 0.8) on an incline: type-A rolling friction
    holds it while tan(theta) <= mu_r (torque balance about the contact, mu_r m g cos R >=
    m g sin R); above, it rolls down at a = 5/7 g (sin theta - mu_r cos theta)."""
    mu_r = 0.1                                          # the angle: atan(0.1) = 5.71 deg
    sim, down, th = _rolling_sphere_on_incline(make_sim, theta_deg, mu_r)
    sim.run(0.05)
    t1, x1, v1 = sim.time, np.dot(sim.positions[0], down), np.dot(sim.velocities[0], down)
    sim.run(0.2)
    x2, v2 = np.dot(sim.positions[0], down), np.dot(sim.velocities[0], down)
    if held:
        assert abs(x2 - x1) < 1e-8 and abs(v2) < 1e-5
    else:
        a = 5 / 7 * 9.81 * (math.sin(th) - mu_r * math.cos(th))
        assert (v2 - v1) / (sim.time - t1) == pytest.approx(a, rel=0.02)


def test_rolling_friction_epsd_stops_a_rolling_sphere(make_sim):
    """Type C (EPSD): the spring torque brings a rolling sphere to rest; it does not rock."""
    sim, m = make_sim(restitution=0.3, friction=0.8, rolling_friction=0.1, density=RHO,
                      shear_modulus=1e8, poisson=NU, gravity=(0, 0, -9.81),
                      model=dem.ContactModel(rolling="epsd"))
    sim.add_spheres(m, positions=[[0, 0, R * (1 - 1e-5)]], radii=R, velocities=[[0.05, 0, 0]],
                    angular_velocities=[[0, 0.05 / R, 0]])
    sim.add_wall(dem.Plane(point=(0, 0, 0), normal=(0, 0, 1)), m)
    sim.set_time_step(0.2)
    sim.run(0.5)
    x_rest = sim.positions[0, 0]
    assert abs(sim.velocities[0, 0]) < 1e-4
    sim.run(0.2)
    assert abs(sim.positions[0, 0] - x_rest) < 1e-6
