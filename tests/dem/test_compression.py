"""The single-seed compression test (dem/labtests/compression.py) at reduced resolution.

Reduced resolution: elements of 0.7 mm (57 elements for Study A's seed instead of 459),
platen at 100 mm/s (the quasi-static check is part of every result and is asserted).
"""
import math

import numpy as np
import pytest

import dem
from dem.labtests.compression import DEFAULTS, CompressionTest

FAST = dict(element_radius=0.7e-3, platen_speed=0.1, final_displacement=2.0e-3)


@pytest.fixture(scope="module")
def fast_test():
    return CompressionTest(**FAST)


@pytest.fixture(scope="module")
def default_result(fast_test):
    return fast_test.run({}, seed=0)


def test_curve_rises_quasi_statically(default_result):
    res = default_result
    c = res.curves["force_displacement"]
    assert c[0, 0] == 0.0 and c[-1, 0] == pytest.approx(2.0e-3, abs=2.5e-5)
    f = lambda d: float(np.interp(d, c[:, 0], c[:, 1]))          # noqa: E731
    assert 0 < f(0.5e-3) < f(1.0e-3) < f(1.5e-3) < f(2.0e-3)
    assert np.all(np.diff(c[1:, 1]) > -0.02 * c[:, 1].max())      # no drop: nothing breaks
    r = res.responses
    assert r["crushing_force"] == pytest.approx(f(2.0e-3), rel=1e-9)
    assert r["peak_force"] >= r["crushing_force"] * (1 - 1e-12)
    assert r["stiffness_n_per_mm"] > 0
    assert math.isnan(r["failure_force"]) and res.info["major_failure_found"] == 0
    # quasi-static: kinetic energy a small fraction of the work; plate and platen agree
    assert r["kinetic_energy_ratio"] < 0.01 and res.info["quasi_static"] == 1
    s = res.curves["support_force"]
    assert np.interp(1.5e-3, s[:, 0], s[:, 1]) == pytest.approx(f(1.5e-3), rel=0.01)
    # the work is the area under the curve
    assert res.info["platen_work"] == pytest.approx(np.trapezoid(c[:, 1], c[:, 0]), rel=1e-9)
    # Study A's bonds (stresses of MPa, stiffnesses ~1e9 N/m^3) are far from breaking at 2 mm
    assert r["bonds_broken_fraction"] == 0 and res.info["max_bond_stress_ratio"] < 1


def test_step_follows_the_contact_stiffness(fast_test, default_result):
    info = default_result.info
    # compressed, the contacts are stiffer than the bonds: the step went down on the way
    assert info["critical_step_smallest"] < info["bond_critical_time_step"]
    assert info["time_step_final"] <= fast_test.bond_step_fraction * info["critical_step_smallest"] * (1 + 1e-9)
    assert info["max_overlap"] > 0.1 * 0.7e-3


def test_weak_bonds_break_and_the_curve_fails(fast_test):
    res = fast_test.run({"bond_normal_strength": 1.5e5, "bond_shear_strength": 1.0e5}, seed=0)
    r = res.responses
    assert r["bonds_broken_fraction"] > 0.05
    assert res.info["major_failure_found"] == 1
    c = res.curves["force_displacement"]
    # the failure point is a point of the curve, the running maximum up to it
    d_fail = 1e-3 * r["failure_displacement_mm"]
    j = int(np.argmin(np.abs(c[:, 0] - d_fail)))
    assert c[j, 0] == pytest.approx(d_fail, abs=1e-9) and c[j, 1] == pytest.approx(r["failure_force"])
    assert r["failure_force"] == pytest.approx(c[:j + 1, 1].max())
    assert r["peak_force"] == pytest.approx(c[:, 1].max())          # the peak is the curve's
    k = int(np.searchsorted(c[:, 0], 1e-3 * r["failure_displacement_mm"]))
    assert c[k:, 1].min() < 0.9 * r["failure_force"]             # it did drop by > 10 %
    b = res.curves["bonds_broken"]
    assert np.all(np.diff(b[:, 1]) >= 0) and b[-1, 1] > 0          # broken over time
    assert res.info["bonds_broken_tension"] + res.info["bonds_broken_shear"] == b[-1, 1]


def test_same_seed_same_result():
    t = CompressionTest(packing="random", **FAST)
    a = t.run({}, seed=3)
    b = t.run({}, seed=3)
    c = t.run({}, seed=4)
    np.testing.assert_equal(a.responses, b.responses)          # NaN == NaN here
    assert np.array_equal(a.curves["force_displacement"], b.curves["force_displacement"])
    assert a.responses["crushing_force"] != c.responses["crushing_force"]


@pytest.mark.parametrize("name,low,high", [("bond_radius", 0.4e-3, 0.8e-3),
                                           ("bond_normal_stiffness", 7e8, 1.4e9)])
def test_force_grows_with_bond_radius_and_normal_stiffness(fast_test, name, low, high):
    lo = fast_test.run({name: low}).responses["crushing_force"]
    hi = fast_test.run({name: high}).responses["crushing_force"]
    assert hi > lo * 1.02


def test_orientation_side_compresses_the_width():
    t = CompressionTest(orientation="side", **FAST)
    flat = CompressionTest(**FAST)
    bs = t.bonded_seed(2 * 1.05 * 0.7e-3)
    res = t.run({})
    assert res.info["model_height"] == pytest.approx(bs.extents[1], rel=1e-12)
    assert flat.run({}).info["model_height"] == pytest.approx(bs.extents[2], rel=1e-12)


def test_formation_distance_and_contact_radius():
    t = CompressionTest(**FAST)
    # the second fcc shell lies at 2 r sqrt(2) = 1.98 mm: a contact radius of 1.05 mm reaches it
    res = t.run({"bond_contact_radius": 1.05e-3})
    assert res.info["bond_formation_distance"] == pytest.approx(2.1e-3)
    assert res.info["n_bonds"] > t.bonded_seed(2 * 1.05 * 0.7e-3).n_bonds
    with pytest.raises(dem.DemInputError, match="not both"):
        t.run({"bond_contact_radius": 0.9e-3, "bond_formation_distance": 1.8e-3})
    with pytest.raises(dem.DemInputError, match="forms no bond"):
        t.run({"bond_contact_radius": 0.5e-3})


@pytest.mark.parametrize("kwargs,match", [
    (dict(element_radius=3e-3), "cannot fill"),
    (dict(element_radius=-1e-3), "element_radius"),
    (dict(platen_speed=0.0), "platen_speed"),
    (dict(final_displacement=1e-3), "final_displacement"),
    (dict(final_displacement=5e-3), "95 %"),
    (dict(orientation="upright"), "orientation"),
    (dict(packing="cubic"), "packing"),
    (dict(seed_width=12e-3), "longest"),
    (dict(bond_damping=2.0), "bond_damping"),
    (dict(time_step_fraction=0.0), "time_step_fraction"),
])
def test_bad_settings_are_refused(kwargs, match):
    with pytest.raises(dem.DemInputError, match=match):
        CompressionTest(**{**FAST, **kwargs})


@pytest.mark.parametrize("params,match", [
    ({"bond_normal_stiffness": -1e9}, "normal_stiffness"),
    ({"bond_normal_strength": 0.0}, "normal_strength"),
    ({"bond_radius": 0.0}, "radius"),
    ({"restitution_seed_seed": 1.5}, "restitution_seed_seed"),
    ({"gravity_constant": 1.0}, "does not take"),
])
def test_bad_parameters_are_refused(fast_test, params, match):
    with pytest.raises(dem.DemInputError, match=match):
        fast_test.run(params)


def test_registered_for_studies():
    from calibrate.labtests import make_labtest
    t = make_labtest("compression", {"platen_speed_mm_s": 100, "element_radius_mm": 0.7})
    assert isinstance(t, CompressionTest)
    assert t.platen_speed == pytest.approx(0.1) and t.element_radius == pytest.approx(7e-4)
    for k in ("bond_normal_stiffness", "bond_shear_stiffness", "bond_normal_strength",
              "bond_shear_strength", "bond_radius", "bond_formation_distance",
              "bond_contact_radius"):
        assert k in t.parameters
    assert set(DEFAULTS) <= set(t.parameters)


@pytest.mark.slow
def test_quasi_static_result_does_not_depend_on_platen_speed():
    """1 mm/s (the source's simulation speed) and 20 mm/s give the same force at 2 mm."""
    slow = CompressionTest(**{**FAST, "platen_speed": 1e-3}).run({})
    fast = CompressionTest(**{**FAST, "platen_speed": 2e-2}).run({})
    assert slow.responses["crushing_force"] == pytest.approx(fast.responses["crushing_force"], rel=0.01)
    assert slow.responses["kinetic_energy_ratio"] < fast.responses["kinetic_energy_ratio"]


@pytest.mark.slow
def test_full_resolution_curve_rises():
    res = CompressionTest(platen_speed=0.05).run({})
    assert res.info["n_elements"] == 459
    c = res.curves["force_displacement"]
    assert np.all(np.diff(c[1:, 1]) > -0.02 * c[:, 1].max())
    assert res.responses["kinetic_energy_ratio"] < 1e-3
    assert 20 < res.responses["crushing_force"] < 200


def test_density_scaling_keeps_the_quasi_static_curve():
    """Mass scaling (density x 100, gravity / 100: the seed keeps its weight) takes a ten
    times larger step and gives the same quasi-static curve as real masses."""
    kw = {**FAST, "platen_speed": 1e-2, "final_displacement": 1.0e-3,
          "crush_displacement": 1.0e-3}
    real = CompressionTest(**kw).run({})
    scaled = CompressionTest(density_scaling=100.0, **kw).run({})
    assert scaled.info["steps"] < 0.15 * real.info["steps"]
    assert scaled.responses["kinetic_energy_ratio"] < 0.01
    assert scaled.responses["crushing_force"] == pytest.approx(
        real.responses["crushing_force"], rel=0.01)
    c0, c1 = real.curves["force_displacement"], scaled.curves["force_displacement"]
    d = np.linspace(0.2e-3, 1.0e-3, 5)
    assert np.allclose(np.interp(d, c1[:, 0], c1[:, 1]), np.interp(d, c0[:, 0], c0[:, 1]),
                       rtol=0.02)


def test_seed_sizes_spread_as_the_measured_volumes():
    """seed_volume_cv: each run's seed is the mean seed scaled so that its volume is drawn
    from a normal distribution of that relative sd (Study A: 9.56 / 75.13), truncated at 3
    sd; a lattice fill of a larger seed has more elements.  Without it every run crushes
    the same seed."""
    from dem.labtests.compression import TOUCHING, CompressionTest

    t = CompressionTest(seed_volume_cv=0.127)
    v = np.array([t.seed_scale(k) ** 3 for k in range(4000)])
    assert v.mean() == pytest.approx(1.0, abs=0.01)
    assert v.std() == pytest.approx(0.127, rel=0.05)
    assert v.min() >= 1 - 3 * 0.127 - 1e-12 and v.max() <= 1 + 3 * 0.127 + 1e-12
    assert t.seed_scale(5) == t.seed_scale(5)
    fd = 2.0 * TOUCHING * t.element_radius
    big = max(range(20), key=t.seed_scale)
    small = min(range(20), key=t.seed_scale)
    assert t.bonded_seed(fd, big).n_elements > t.bonded_seed(fd, small).n_elements
    same = CompressionTest()
    assert same.seed_scale(3) == 1.0
    assert same.bonded_seed(fd, 1).n_elements == same.bonded_seed(fd, 2).n_elements
