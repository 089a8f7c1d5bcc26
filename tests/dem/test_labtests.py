"""Virtual lab tests: cylinder lift (Study A) and seed box (Study B).

Physics checks (frictionless spheres spread flat; friction raises the angle), seeded
determinism, the result's contents, and bad input.  The runs are small (a few hundred
seeds, a softer seed, a coarser step) so that the file stays near a minute on 2 cores;
the angle-recovery checks of the measurement itself are in test_measure.py.
"""
import numpy as np
import pytest

import dem
from dem.labtests import CylinderLift, SeedBox

# rigid multi-sphere seeds, as the reduced presets use them
SPHERES = 3

FRICTIONLESS = {"friction_seed_seed": 0.0, "rolling_friction_seed_seed": 0.0,
                "friction_seed_wall": 0.0, "rolling_friction_seed_wall": 0.0}


def small_lift(**kw):
    """A 25 g cylinder lift, ten times softer seeds: a few seconds."""
    base = dict(n_spheres=SPHERES, seed_mass=0.025, shear_modulus_scale=0.1,
                time_step_fraction=0.25, threads=1)
    base.update(kw)
    return CylinderLift(**base)


def small_box(**kw):
    """A seed box filled to 80 mm, 0.35 of its width (and of the count): 1,290 seeds; a
    40 mm disk with a 10 mm rim, so that the seeds that run out build a pile on it."""
    base = dict(n_spheres=SPHERES, count_scale=0.35, fill_height=0.08, disk_diameter=0.04,
                rim_height=0.01, shear_modulus_scale=0.1, time_step_fraction=0.3, threads=1,
                flow_time_cap=6.0)
    base.update(kw)
    return SeedBox(**base)


@pytest.fixture(scope="module")
def lift_runs():
    """The same small lift with seed 1 twice and seed 2 once."""
    test = small_lift()
    return test, [test.run({}, seed=1), test.run({}, seed=1), test.run({}, seed=2)]


def test_lift_result_contents(lift_runs):
    test, (res, _, _) = lift_runs
    assert set(res.responses) == {"stacking_angle", "stacking_angle_sd"}
    assert 10.0 < res.responses["stacking_angle"] < 60.0
    assert res.responses["stacking_angle_sd"] >= 0.0
    P, R = res.snapshot["positions"], res.snapshot["radii"]
    n = int(res.info["n_spheres_total"])
    assert P.shape == (n, 3) and R.shape == (n,) and res.snapshot["velocities"].shape == (n, 3)
    assert res.snapshot["body"].shape == (n,)
    assert res.images["stacking_angle"][:8] == b"\x89PNG\r\n\x1a\n"
    info = res.info
    for key in ("sim_time", "steps", "wall_seconds", "n_seeds", "fill_time", "lift_time", "pile_time"):
        assert info[key] > 0, key
    # the mass reached is the target to within one seed
    assert 0.025 <= info["seed_mass"] < 0.025 + 1.5 * 954 * 75.13e-9
    # lifted only until the cylinder cleared the seeds, far less than its 150 mm
    assert info["lift_cleared"] == 1 and info["lift_distance"] < 0.08
    assert info["fill_settled"] == 1 and info["pile_settled"] == 1
    assert info["pile_height"] > 0.005
    # the measurement is the one users call
    again = dem.measure_pile_angle(P, R, pixel_size=test.settings["pixel_size"], axis_center=(0, 0))
    assert again["angle"] == pytest.approx(res.responses["stacking_angle"])


def test_lift_same_seed_same_result_other_seed_differs(lift_runs):
    _, (a, b, c) = lift_runs
    assert a.responses == b.responses
    np.testing.assert_array_equal(a.snapshot["positions"], b.snapshot["positions"])
    assert not np.array_equal(a.snapshot["positions"][:50], c.snapshot["positions"][:50])
    assert a.responses["stacking_angle"] != c.responses["stacking_angle"]


def test_frictionless_spheres_spread_flat():
    # frictionless spheres never stop spreading on the plate: the pile is measured after
    # 0.3 s, when the layer is still connected in the side views.  SPEC's type-A law: on a
    # one-sphere seed its lever is the sphere's radius (the test's default lever, 0.35 mm,
    # is the element radius of Study A's many-sphere seed)
    test = CylinderLift(n_spheres=1, seed_mass=0.03, shear_modulus_scale=0.1,
                        time_step_fraction=0.25, threads=1, pile_time_cap=0.3,
                        rolling_model="constant_torque")
    res = test.run(FRICTIONLESS, seed=4)
    assert res.responses["stacking_angle"] < 5.0
    rough = test.run({}, seed=4)          # the same seeds with Study A's friction stand up
    assert rough.responses["stacking_angle"] > 15.0


def test_seed_box_run():
    test = small_box()
    res = test.run({}, seed=3)
    r = res.responses
    assert set(r) == {"repose_angle", "repose_angle_se", "accumulation_angle", "accumulation_angle_sd"}
    # seeds 3-8 gave repose 40.9-46.2 deg and accumulation 9.9-18.8 deg on this small disk
    # (107-124 seeds on it); frictionless spheres spread below 5 deg.  The last seeds trickle
    # out of this narrow box for a long time: seed 3 stopped at 3.8 s on one machine, after
    # 2.5 s on another (the run ends at the stop, so the 6 s cap costs nothing more)
    assert 15.0 < r["repose_angle"] < 60.0 and 5.0 < r["accumulation_angle"] < 60.0
    info = res.info
    # the fill height asked for is reached (the count follows from fill_solid_fraction)
    assert 0.07 < info["fill_height"] < 0.10
    assert info["fill_settled"] == 1 and info["flow_stopped"] == 1
    assert info["seeds_in_box"] + info["seeds_in_funnel"] + info["seeds_on_disk"] \
        + info["seeds_spilled"] <= info["n_seeds"]
    assert info["seeds_on_disk"] > 50 and info["seeds_in_box"] > 0.4 * info["n_seeds"]
    # the seeds that ran over the rim left the simulation at the sink; the snapshot holds the
    # others, whole
    k = int(info["spheres_per_seed"])
    assert res.snapshot["positions"].shape[0] == k * (info["n_seeds"] - info["seeds_removed"])
    assert 0 <= info["seeds_removed"] <= info["seeds_spilled"]
    for name in ("repose_angle", "accumulation_angle"):
        assert res.images[name][:4] == b"\x89PNG"


@pytest.mark.parametrize("kw, match", [
    (dict(cylinder_diameter=0.008), r"cylinder_diameter = 0.008 m is not larger than the largest seed.*allowed range \(0.0"),
    (dict(seed_mass=2.0), r"seed_mass = 2.0 kg .*does not fit.*allowed range \(0, 0.1"),
    (dict(lift_speed=0.0), r"lift_speed = 0.0 is outside the allowed range \(0, inf\) m/s"),
    (dict(lift_speed=-0.05), r"lift_speed = -0.05 is outside the allowed range \(0, inf\) m/s"),
    (dict(n_spheres=0), r"n_spheres = 0 is outside the allowed range \[1, 40\]"),
    (dict(mass_scale=1.5), r"mass_scale = 1.5 is outside the allowed range \(0, 1\]"),
    (dict(time_step_fraction=2.0), r"time_step_fraction = 2.0 is outside the allowed range \(0, 1\]"),
    (dict(cylinder_height=0.002), r"cylinder_height = 0.002 m is not larger than the largest seed"),
    (dict(seed_volume_sd=40e-9), r"seed_volume_mean - volume_truncate \* seed_volume_sd"),
    (dict(rolling_model="sticky"), r"rolling_model = 'sticky' is not one of"),
    (dict(lift_sped=0.05), r"unknown setting\(s\) 'lift_sped'"),
    (dict(fidelity="cheap"), r"fidelity = 'cheap' is not one of: 'full', 'reduced'"),
    (dict(friction_seed_seed=-0.1), r"friction_seed_seed = -0.1 is outside the allowed range \[0, inf\)"),
])
def test_lift_bad_settings(kw, match):
    with pytest.raises(dem.DemInputError, match=match):
        CylinderLift(**{"n_spheres": SPHERES, **kw})


def test_lift_bad_run_input():
    test = small_lift()
    with pytest.raises(dem.DemInputError, match=r"does not take parameter 'bond_radius'"):
        test.run({"bond_radius": 5e-4}, seed=0)
    with pytest.raises(dem.DemInputError, match=r"restitution_seed_seed = 1.5 is outside the allowed range \(0, 1\]"):
        test.run({"restitution_seed_seed": 1.5}, seed=0)
    with pytest.raises(dem.DemInputError, match=r"seed_poisson = 0.5 is outside the allowed range \[0, 0.5\)"):
        test.run({"seed_poisson": 0.5}, seed=0)
    with pytest.raises(dem.DemInputError, match=r"seed = -1 must be an integer >= 0"):
        test.run({}, seed=-1)
    # a mass that fits at the default density can stop fitting at a lighter seed
    tight = CylinderLift(n_spheres=SPHERES, seed_mass=0.1, cylinder_height=0.12)
    with pytest.raises(dem.DemInputError, match=r"seed_mass = 0.1 kg .*does not fit"):
        tight.run({"seed_density": 400.0}, seed=0)


@pytest.mark.parametrize("kw, match", [
    (dict(outlet_height=0.005), r"outlet_height = 0.005 m must let the largest seed through.*allowed range \(0.01"),
    (dict(outlet_height=0.25), r"outlet_height = 0.25 m .*allowed range \(0.01\d*, 0.2\) m"),
    (dict(box_width=0.009), r"box_width = 0.009 m is not larger than the largest seed"),
    (dict(funnel_top_diameter=0.06), r"funnel_top_diameter = 0.06 m does not cover the outlet.*allowed range \[0.078"),
    (dict(funnel_bottom_diameter=0.13), r"funnel_top_diameter = 0.12 m must exceed funnel_bottom_diameter"),
    (dict(n_seeds=60000), r"n_seeds = 60000 does not fit in the box.*allowed range \[1, \d+\]"),
    (dict(n_seeds=0), r"n_seeds = 0 is outside the allowed range \[1, "),
    (dict(fill_height=0.3), r"fill_height = 0.3 m is not below the box top"),
    (dict(drop_height=0.01), r"drop_height = 0.01 m must be above the rim"),
    (dict(wall_poisson=0.5), r"wall_poisson = 0.5 is outside the allowed range \[0, 0.5\)"),
    (dict(time_step_fraction=3.0), r"time_step_fraction = 3.0 is outside the allowed range \(0, 2.5\]"),
])
def test_seed_box_bad_settings(kw, match):
    with pytest.raises(dem.DemInputError, match=match):
        SeedBox(**{"n_spheres": SPHERES, **kw})


def test_seed_box_step_above_its_seed_models_limit_is_refused_by_name():
    """A step above 1 Rayleigh time is the 5-sphere seed's (its limit 1.81, Simulation.
    step_limit), not every seed model's: the 2-sphere seed's limit is its Rayleigh time, and
    the run stops before its fill with the setting named and the range it has."""
    with pytest.raises(dem.DemInputError,
                       match=r"seed_box: time_step_fraction = 1.5: .*must be in \(0, 1\] here"):
        small_box(n_spheres=2, time_step_fraction=1.5).run({}, seed=0)


def test_seed_box_fill_height_sets_the_count():
    test = SeedBox(n_spheres=SPHERES, fill_height=0.15)
    # 0.15 m x 0.15 m x 0.05 m at solid fraction 0.52, seeds of the ellipsoid's volume
    v = np.pi / 6 * 9.04e-3 * 4.66e-3 * 4.06e-3
    assert test.n_seeds == pytest.approx(0.15 * 0.15 * 0.05 * 0.52 / v, abs=2)
    assert SeedBox(n_spheres=SPHERES).n_seeds == 5272
    assert SeedBox(n_spheres=SPHERES, count_scale=0.5).n_seeds == 2636
    with pytest.raises(dem.DemInputError, match=r"count_scale = 0.1 narrows the box"):
        SeedBox(n_spheres=SPHERES, count_scale=0.1).run({}, seed=0)


def test_settings_documented():
    for cls in (CylinderLift, SeedBox):
        rows = cls(n_spheres=SPHERES).settings_table()
        names = {r[0] for r in rows}
        assert set(cls.parameters) <= names
        for name, default, reduced, unit, meaning in rows:
            assert unit and meaning, name
        assert cls.name in ("cylinder_lift", "seed_box")


def test_small_seed_box_preset_is_the_reduced_seeds_in_a_full_width_box():
    """The trend device (benchmarks/labtest_trends.py): the reduced seed box's seeds in a box of
    the full 50 mm width, 75 mm long, filled to 60 mm (the outlet's height): about 1,300
    seeds; the reduced box is 20 mm wide and holds about 930."""
    small, reduced = SeedBox(fidelity="small"), SeedBox(fidelity="reduced")
    s = small.settings
    assert s["count_scale"] == 1.0 and s["box_width"] == pytest.approx(0.05)
    assert s["fill_height"] == pytest.approx(s["outlet_height"])
    assert s["n_spheres"] == reduced.settings["n_spheres"] == 2
    assert 1200 < small.n_seeds < 1400 and 850 < reduced.n_seeds < 1000


def test_full_device_preset_is_study_b_with_the_reduced_seeds():
    """The seed box's trend device (benchmarks/labtest_trends.py): Study B's box, disk and
    5,272 seeds, with the reduced seed box's seed model and stiffness (2 spheres, G x 0.02, 30 % of
    the Rayleigh time)."""
    dev, full, reduced = (SeedBox(fidelity=f) for f in ("full_device", "full", "reduced"))
    for key in ("box_length", "box_width", "outlet_height", "disk_diameter", "rim_height",
                "count_scale", "fill_height", "flow_time_cap"):
        assert dev.settings[key] == full.settings[key], key
    for key in ("n_spheres", "shear_modulus_scale", "time_step_fraction"):
        assert dev.settings[key] == reduced.settings[key], key
    assert dev.n_seeds == full.n_seeds == 5272
