"""The free-drop restitution test against physics.

With the Hertz-Mindlin damping of docs/sources.md the normal coefficient of restitution of a
sphere on a plate is the input restitution whatever the impact speed, so the rebound height
of a sphere dropped from H is e^2 H and sqrt(h / H) recovers e (less the small impulse of
gravity during the contact, g t_c / v_rebound: 0.3 % at e = 0.46).  Free flight integrated
by velocity Verlet is exact, so the long flight steps cost nothing in accuracy.
"""
import math

import numpy as np
import pytest

from dem.errors import DemInputError
from dem.labtests.base import PARAMETERS, LabResult
from dem.labtests.drop import DEFAULTS, DropTest
from dem.shapes import seed_volume


@pytest.fixture(scope="module")
def exact():
    """A drop with no release scatter (the nominal height exactly)."""
    return DropTest(release_height_sd=0.0)


def test_protocol():
    t = DropTest()
    assert t.name == "drop"
    assert set(t.parameters) <= set(PARAMETERS)
    assert set(t.parameters) == {"restitution_seed_wall", "friction_seed_wall",
                                 "rolling_friction_seed_wall", "seed_shear_modulus",
                                 "seed_poisson", "seed_density"}
    res = t.run({}, seed=0)
    assert isinstance(res, LabResult)
    assert set(res.responses) == set(t.responses) == {"restitution", "rebound_height_mm"}
    assert res.snapshot["positions"].shape == (1, 3) and res.snapshot["radii"].shape == (1,)


@pytest.mark.parametrize("e", [0.3, 0.46, 0.7, 0.9])
def test_measured_restitution_is_the_input_within_2_percent(exact, e):
    res = exact.run({"restitution_seed_wall": e}, seed=3)
    assert res.responses["restitution"] == pytest.approx(e, rel=0.02)
    # the rebound speed ratio is e too (Hertz-Mindlin restitution, SPEC damping)
    assert res.info["rebound_speed"] / res.info["impact_speed"] == pytest.approx(e, rel=0.02)


def test_apex_is_the_ballistic_height_of_the_rebound(exact):
    """The run stops at the apex: h equals v^2 / (2 g) of the lift-off speed (exact Verlet)."""
    res = exact.run({"restitution_seed_wall": 0.46}, seed=1)
    v = res.info["rebound_speed"]
    h = res.responses["rebound_height_mm"] * 1e-3
    # lift-off is detected within one chunk of the contact: the sphere is a little above r
    assert h == pytest.approx(v * v / (2 * 9.81), rel=5e-3)
    assert abs(res.snapshot["velocities"][0, 2]) < 1e-9


def test_contact_duration_is_hertz(exact):
    """Contact time close to Johnson's elastic t_c = 2.94 delta_max / v (damping changes it a
    little); largest overlap close to the elastic delta_max."""
    res = exact.run({"restitution_seed_wall": 0.9}, seed=1)
    p = DEFAULTS
    r = exact.radius
    m = p["seed_density"] * 4 / 3 * math.pi * r ** 3
    e_seed = 2 * p["seed_shear_modulus"] * (1 + p["seed_poisson"])
    e_wall = 2 * exact.wall_shear_modulus * (1 + exact.wall_poisson)
    e_eff = 1 / ((1 - p["seed_poisson"] ** 2) / e_seed + (1 - exact.wall_poisson ** 2) / e_wall)
    v = res.info["impact_speed"]
    d_max = (15 * m * v * v / (16 * e_eff * math.sqrt(r))) ** 0.4
    assert res.info["max_overlap"] == pytest.approx(d_max, rel=0.06)
    assert res.info["contact_duration"] == pytest.approx(2.9432 * d_max / v, rel=0.06)


def test_sphere_has_the_volume_of_the_seed_axes():
    t = DropTest(seed_length=9.04e-3, seed_width=4.66e-3, seed_thickness=4.06e-3)
    v = seed_volume(9.04e-3, 4.66e-3, 4.06e-3)
    assert 4 / 3 * math.pi * t.radius ** 3 == pytest.approx(v, rel=1e-12)


def test_release_perturbation_is_seeded_and_scales_as_the_drop_height():
    t = DropTest()
    a = t.run({}, seed=11)
    b = t.run({}, seed=11)
    assert a.responses == b.responses
    np.testing.assert_array_equal(a.snapshot["positions"], b.snapshot["positions"])
    es = [t.run({}, seed=s).responses["restitution"] for s in range(6)]
    assert np.std(es) > 1e-4                       # replicates differ
    # ... by their release height (e is computed with the nominal H), and at the default
    # step by where the contact falls on the step grid (+/- 0.15 %); at a 10x finer step
    # only the release height is left
    fine = DropTest(time_step_fraction=0.002)
    ratios = []
    for s in range(6):
        r = fine.run({}, seed=s)
        ratios.append(r.responses["restitution"] / math.sqrt(r.info["release_height"] / 0.15))
    assert np.ptp(ratios) / np.mean(ratios) < 5e-4


def test_lateral_speed_and_spin_do_not_change_the_normal_rebound():
    quiet = DropTest(release_height_sd=0.0, lateral_speed_sd=0.0, spin_sd=0.0).run({}, seed=5)
    noisy = DropTest(release_height_sd=0.0, lateral_speed_sd=0.05, spin_sd=20.0).run({}, seed=5)
    assert noisy.responses["restitution"] == pytest.approx(quiet.responses["restitution"], rel=2e-3)
    assert np.linalg.norm(noisy.snapshot["positions"][0, :2]) > 0.0   # it did move sideways


def test_divergence_is_a_floating_point_error():
    """A time step near the contact time creates energy: the sphere rebounds above its release
    height, which the test reports as divergence (as the engine does for NaN positions); a
    contact resolved by too few steps is refused too."""
    with pytest.raises(FloatingPointError, match="diverged"):
        DropTest(time_step_fraction=0.5).run({"seed_density": 1e6}, seed=0)
    with pytest.raises(FloatingPointError, match=r"resolved by \d time step"):
        DropTest(time_step_fraction=0.5).run({}, seed=0)
    DropTest(time_step_fraction=0.1).run({}, seed=0)        # 20 steps: fine


@pytest.mark.parametrize("kwargs, match", [
    ({"drop_height": -0.1}, "drop_height"),
    ({"time_step_fraction": 1.5}, "time_step_fraction"),
    ({"wall_poisson": 0.5}, "wall_poisson"),
    ({"seed_length": 4e-3, "seed_width": 5e-3, "seed_thickness": 9e-3}, "longest"),
    ({"rolling_model": "sticky"}, "rolling"),
    ({"threads": 1.5}, "threads"),
    ({"release_height_sd": 0.05}, "release_height_sd"),
])
def test_bad_settings(kwargs, match):
    with pytest.raises(DemInputError, match=match):
        DropTest(**kwargs)


@pytest.mark.parametrize("params, match", [
    ({"restitution_seed_seed": 0.3}, "does not take"),
    ({"restitution_seed_wall": 1.5}, "restitution"),
    ({"friction_seed_wall": float("nan")}, "finite"),
])
def test_bad_parameters(params, match):
    with pytest.raises(DemInputError, match=match):
        DropTest().run(params, seed=0)
