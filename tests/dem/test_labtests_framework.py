"""The four lab tests on one framework (dem/labtests/settings.py, sources.py, base.LabTest):
the protocol, the shared settings defined once, the defaults from the source studies'
tables, the presets ("full" everywhere, a dict as well), and the generated docs tables.
Nothing here runs a simulation."""
from pathlib import Path

import pytest

import dem
from calibrate.labtests import make_labtest
from dem.labtests import CompressionTest, CylinderLift, DropTest, LabTest, SeedBox
from dem.labtests.settings import COMMON, CONTACT_PARAMETERS, labtests_markdown
from dem.labtests.sources import PLEXIGLASS, STEEL, STUDY_A, STUDY_B

CHEAP = {CylinderLift: {"n_spheres": 3}, SeedBox: {"n_spheres": 3}, DropTest: {},
         CompressionTest: {"element_radius": 0.7e-3}}
SOURCE = {CylinderLift: (STUDY_A, STEEL), SeedBox: (STUDY_B, PLEXIGLASS),
          DropTest: (STUDY_A, STEEL), CompressionTest: (STUDY_A, STEEL)}
ALL = list(CHEAP)


@pytest.mark.parametrize("cls", ALL)
def test_every_test_satisfies_the_protocol(cls):
    t = cls(**CHEAP[cls])
    assert isinstance(t, LabTest)
    assert set(t.responses) == set(t.response_units)
    rows = t.settings_table()
    assert [r[0] for r in rows] == list(cls.SETTINGS) == list(t.settings)
    assert set(t.parameters) <= {r[0] for r in rows}
    for name, default, reduced, unit, meaning in rows:
        assert unit and meaning, name


@pytest.mark.parametrize("cls", ALL)
def test_shared_settings_are_defined_once(cls):
    """A setting the tests share has one unit, kind and range everywhere (its default and,
    for the drop test's step and threads, its wording are the test's own; a test may also take
    None for a value it chooses itself, as the seed box's step).  The seed box's step alone
    reaches above 1 Rayleigh time: its clumps' step limit allows it (Simulation.step_limit),
    and the run refuses a step above its seed model's limit by the setting's name."""
    from dem.labtests.seed_box import STEP_FRACTION_MAX

    for k, sp in cls.SETTINGS.items():
        if k in COMMON:
            c = COMMON[k]
            hi = STEP_FRACTION_MAX if (cls.name, k) == ("seed_box", "time_step_fraction") else c.hi
            assert (sp.unit, sp.kind.rstrip("?"), sp.lo, sp.hi, sp.lo_open, sp.hi_open, sp.choices) == \
                (c.unit, c.kind.rstrip("?"), c.lo, hi, c.lo_open, c.hi_open, c.choices), (cls.name, k)
    # the seed, wall, rolling and performance settings every test has
    for k in ("seed_length", "seed_width", "seed_thickness", "wall_density",
              "wall_shear_modulus", "wall_poisson", "rolling_model", "rolling_lever",
              "time_step_fraction", "threads"):
        assert k in cls.SETTINGS, (cls.name, k)


@pytest.mark.parametrize("cls", ALL)
def test_defaults_come_from_the_source_tables(cls):
    seed, wall = SOURCE[cls]
    s = cls.SETTINGS
    for k in ("seed_length", "seed_width", "seed_thickness"):
        assert s[k].default == seed.value(k) and seed.name in s[k].meaning
    for k in ("wall_density", "wall_shear_modulus", "wall_poisson"):
        assert s[k].default == wall.value(k)
    for k in cls.parameters:
        # the compression test's element density has no default: it is compensated from
        # seed_real_density (test_one_seed_density_per_source)
        if k in seed.facts and not (cls is CompressionTest and k == "seed_density"):
            assert s[k].default == seed.value(k), (cls.name, k)
            assert seed.name in s[k].meaning, (cls.name, k)


def test_one_seed_density_per_source():
    """Study A's measured 954 kg/m^3 for every seed model of Study A (the compression test
    compensates it for its bonded fill itself); 1063 is the density of the source's own
    sphere fill and is no default."""
    assert DropTest().settings["seed_density"] == 954.0
    assert CylinderLift.SETTINGS["seed_density"].default == 954.0
    assert CompressionTest.SETTINGS["seed_real_density"].default == 954.0
    assert CompressionTest.SETTINGS["seed_density"].default is None
    assert SeedBox.SETTINGS["seed_density"].default == 979.3
    assert STUDY_A.value("model_density") == 1063.0


@pytest.mark.parametrize("cls", ALL)
def test_fidelity_full_a_preset_and_a_dict(cls):
    full = cls(**CHEAP[cls])
    assert "full" in cls.PRESETS and cls.PRESETS["full"] == {}
    assert cls(fidelity="full", **CHEAP[cls]).settings == full.settings
    key = "time_step_fraction"
    d = cls(fidelity={key: 0.01}, **CHEAP[cls])
    assert d.settings[key] == 0.01
    assert {k: v for k, v in d.settings.items() if k != key} == \
        {k: v for k, v in full.settings.items() if k != key}
    with pytest.raises(dem.DemInputError, match=r"fidelity = 'cheap' is not one of: 'full'"):
        cls(fidelity="cheap", **CHEAP[cls])
    with pytest.raises(dem.DemInputError, match=r"unknown setting\(s\) 'no_such'"):
        cls(fidelity={"no_such": 1.0}, **CHEAP[cls])


@pytest.mark.parametrize("name, cls", [("drop", DropTest), ("compression", CompressionTest),
                                       ("cylinder_lift", CylinderLift), ("seed_box", SeedBox)])
def test_studies_reach_every_test_with_a_preset_or_a_dict(name, cls):
    """A study's `fidelity: full` arrives as fidelity="full", a dict as its settings."""
    base = {k: v for k, v in CHEAP[cls].items()}
    t = make_labtest(name, {**base, "fidelity": "full"})
    assert isinstance(t, cls) and t.fidelity == "full"
    t = make_labtest(name, {**base, "time_step_fraction": 0.01})
    assert t.settings["time_step_fraction"] == 0.01


def test_compression_reduced_is_the_crush_studies_mass_scaling():
    """studies/cottonseed_crush.yaml's `fidelity: {density_scaling: 100}` is the reduced
    preset."""
    red = CompressionTest(fidelity="reduced", element_radius=0.7e-3)
    typed = make_labtest("compression", {"density_scaling": 100, "element_radius_mm": 0.7})
    assert red.density_scaling == typed.density_scaling == 100.0
    assert red.settings == typed.settings


def test_uniform_error_format_for_the_former_keyword_tests():
    with pytest.raises(dem.DemInputError,
                       match=r"drop: drop_height = -0.1 is outside the allowed range \(0, inf\) m"):
        DropTest(drop_height=-0.1)
    with pytest.raises(dem.DemInputError,
                       match=r"compression: platen_speed = 0.0 is outside the allowed range "
                             r"\(0, 10\] m/s"):
        CompressionTest(platen_speed=0.0)
    with pytest.raises(dem.DemInputError, match=r"compression: packing = 'cubic' is not one of"):
        CompressionTest(packing="cubic")


def test_docs_hold_the_generated_settings_tables():
    """docs/labtests.md holds `python -m dem.labtests`'s output as printed."""
    page = (Path(__file__).resolve().parents[2] / "docs" / "labtests.md").read_text()
    assert labtests_markdown() in page, ("docs/labtests.md is out of date: paste the output "
                                         "of `python -m dem.labtests`")


def test_contact_parameters_of_the_pile_tests():
    assert CylinderLift.parameters == SeedBox.parameters == CONTACT_PARAMETERS
