"""The lab tests' settings: one framework, the settings they share defined once.

A lab test's constructor takes ``fidelity`` (a preset name, or a dict of settings applied
on top of "full") and any of its :class:`Setting` entries as keywords.  The values are the
defaults, then the preset, then the caller's, each checked against its range
(:func:`resolve_settings`; a bad value is a :class:`~dem.errors.DemInputError` in one
format: ``<test>: <name> = <value> is outside the allowed range (lo, hi] <unit>``).

The settings several tests share (the seed's axes and volume distribution, spheres per
seed, the wall material, the rolling law and its lever, the fidelity scales, settling, the
side-view measurement, threads) are defined once here, in :data:`COMMON` and the group
functions; a test picks the ones it has and adds its own.  Defaults that come from a source
study are taken from :mod:`dem.labtests.sources` and name it in their meaning.

``python -m dem.labtests`` prints the Markdown tables of docs/labtests.md
(``tests/dem/test_labtests_framework.py`` checks that the page holds them).
"""
from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass

import numpy as np

from dem.contact.rolling import ROLLING_LAWS
from dem.errors import DemInputError
from dem.labtests.base import check_params
from dem.labtests.sources import Source
from dem.simulation import SKIN_STEPS as SIM_SKIN_STEPS


def _check(test: str, name: str, value, lo=None, hi=None, lo_open=True, hi_open=False, unit=""):
    """A finite number in the range; DemInputError naming the setting and the range."""
    try:
        v = float(value)
    except (TypeError, ValueError, OverflowError):
        raise DemInputError(f"{test}: {name} = {value!r} must be a number ({unit})") from None
    ok = math.isfinite(v)
    if ok and lo is not None:
        ok = v > lo if lo_open else v >= lo
    if ok and hi is not None:
        ok = v < hi if hi_open else v <= hi
    if not ok:
        lo_s = "-inf" if lo is None else f"{lo:.6g}"
        hi_s = "inf" if hi is None else f"{hi:.6g}"
        rng = f"{'(' if lo_open or lo is None else '['}{lo_s}, {hi_s}{')' if hi_open or hi is None else ']'}"
        u = f" {unit}" if unit else ""
        raise DemInputError(f"{test}: {name} = {value!r} is outside the allowed range {rng}{u}")
    return v


def _check_int(test: str, name: str, value, lo: int, hi: int):
    try:
        whole = not isinstance(value, bool) and float(value) == int(value)
    except (TypeError, ValueError, OverflowError):
        whole = False
    if not whole:
        raise DemInputError(f"{test}: {name} = {value!r} must be an integer in [{lo}, {hi}]")
    v = int(value)
    if not lo <= v <= hi:
        raise DemInputError(f"{test}: {name} = {value!r} is outside the allowed range [{lo}, {hi}]")
    return v


@dataclass(frozen=True)
class Setting:
    """One constructor setting of a lab test: default, unit, meaning and allowed values.

    kind: "float" (range lo..hi, open or closed ends), "int" (lo..hi inclusive), "bool",
    "choice" (one of ``choices``), "floats" (a non-empty tuple of floats in lo..hi), "str"
    (text), and "float?"/"int?"/"str?" (as float/int/str, or None).
    """

    default: object
    unit: str
    meaning: str
    kind: str = "float"
    lo: float | None = 0.0
    hi: float | None = None
    lo_open: bool = True
    hi_open: bool = False
    choices: tuple = ()

    def but(self, **changes) -> "Setting":
        """This setting with some fields changed (a test's own default or wording)."""
        return dataclasses.replace(self, **changes)

    def check(self, test: str, name: str, value):
        kind = self.kind
        if kind.endswith("?"):
            if value is None:
                return None
            kind = kind[:-1]
        if kind == "float":
            return _check(test, name, value, self.lo, self.hi, self.lo_open, self.hi_open, self.unit)
        if kind == "int":
            return _check_int(test, name, value, int(self.lo), int(self.hi))
        if kind == "bool":
            if not isinstance(value, (bool, np.bool_)):
                raise DemInputError(f"{test}: {name} = {value!r} must be True or False")
            return bool(value)
        if kind == "choice":
            if not isinstance(value, str) or value not in self.choices:
                raise DemInputError(f"{test}: {name} = {value!r} is not one of: "
                                    + ", ".join(repr(c) for c in self.choices))
            return value
        if kind == "str":
            if isinstance(value, os.PathLike):
                value = os.fspath(value)
            if not isinstance(value, str) or not value:
                raise DemInputError(f"{test}: {name} = {value!r} must be text ({self.meaning})")
            return value
        if kind == "floats":
            vals = np.atleast_1d(np.asarray(value, dtype=object)).tolist()
            if not vals:
                raise DemInputError(f"{test}: {name} must hold at least one value")
            return tuple(_check(test, f"{name}[{i}]", v, self.lo, self.hi, self.lo_open,
                                self.hi_open, self.unit) for i, v in enumerate(vals))
        raise AssertionError(kind)


def resolve_settings(test: str, specs: dict, presets: dict, fidelity, overrides: dict) -> dict:
    """Defaults, then the fidelity preset (a name of ``presets``, or a dict of settings on
    top of "full"), then the caller's values; each validated."""
    if isinstance(fidelity, dict):
        preset = dict(fidelity)
    elif isinstance(fidelity, str) and fidelity in presets:
        preset = presets[fidelity]
    else:
        raise DemInputError(f"{test}: fidelity = {fidelity!r} is not one of: "
                            + ", ".join(repr(k) for k in presets)
                            + " (or a dict of settings)")
    unknown = sorted((set(overrides) | set(preset)) - set(specs))
    if unknown:
        raise DemInputError(f"{test}: unknown setting(s) {', '.join(map(repr, unknown))}; settings: "
                            + ", ".join(sorted(specs)))
    vals = {k: sp.default for k, sp in specs.items()}
    vals.update(preset)
    vals.update(overrides)
    return {k: specs[k].check(test, k, v) for k, v in vals.items()}


def settings_table(specs: dict, presets: dict) -> list[tuple]:
    """(name, default, reduced, unit, meaning) rows, for documentation."""
    red = presets.get("reduced", {})
    return [(k, sp.default, red.get(k, sp.default), sp.unit, sp.meaning) for k, sp in specs.items()]


class SettingsMixin:
    """What every lab test built on this framework shares: the resolved ``settings``, its
    ``fidelity``, the documentation table and the per-run parameter values.  A test class
    sets ``SETTINGS``, ``PRESETS``, ``name`` and ``parameters``."""

    SETTINGS: dict
    PRESETS: dict

    def _resolve(self, fidelity, overrides: dict) -> dict:
        self.fidelity = fidelity
        self.settings = resolve_settings(self.name, self.SETTINGS, self.PRESETS, fidelity,
                                         overrides)
        return self.settings

    def settings_table(self) -> list[tuple]:
        """(name, default, reduced, unit, meaning) of every setting."""
        return settings_table(self.SETTINGS, self.PRESETS)

    def _run_settings(self, params: dict | None) -> tuple[dict, dict]:
        """(the settings of one run, with the given parameters checked against their
        settings' ranges; the given parameters as floats)."""
        given = check_params(params, self.parameters, self.name)
        s = dict(self.settings)
        for k, v in given.items():
            s[k] = self.SETTINGS[k].check(self.name, k, v)
        return s, given


# --------------------------------------------------------------------------------------
# the settings the tests share

def _frac(default, meaning, **kw):
    return Setting(default, "-", meaning, hi=1.0, **kw)


# The Verlet skin of the lab tests' neighbour lists (the engine's own default is 0.5 x the
# smallest radius): 1.0 about halves the list rebuilds of the reduced seed box, with the
# same responses (docs/labtests.md, "Fidelity knobs"; bench_labtests.py --skin).
SKIN_FACTOR = Setting(1.0, "-", "fidelity: Verlet skin of the neighbour lists as a multiple of "
                      "the smallest element radius (wider: fewer list rebuilds while seeds fall "
                      "fast, more candidate pairs per step; no effect on the physics)", hi=10.0)
SKIN_STEPS = Setting(SIM_SKIN_STEPS, "steps", "fidelity: a sphere moving fast when the "
                     "neighbour lists are built takes its speed times this many steps as its own "
                     "half skin, up to two skins (the lists last longer while a few seeds fall "
                     "fast; no effect on the physics beyond rounding); 0: half the skin for "
                     "every sphere", lo=0.0, hi=1e4, lo_open=False)
# Particles renumbered along a space-filling curve (dem.Simulation.sort_spatially) this often:
# a sort makes the steps of a mixed flow faster and costs about ten steps' time, so every
# 0.02 s of simulated time (about 1,500 steps in Study B's seed box) it costs < 1 %.
SORT_INTERVAL = Setting(0.02, "s", "fidelity: simulated time between renumberings of the "
                        "particles along a space-filling curve (memory order follows space; "
                        "no effect on the physics beyond rounding); 0: never", lo=0.0,
                        lo_open=False)

COMMON: dict[str, Setting] = {
    # seed model
    "volume_truncate": Setting(3.0, "sd", "volume distribution truncated at +/- this many sd"),
    "n_spheres": Setting(5, "-", "spheres per seed: 1 = one sphere of the model seed's volume, "
                         ">= 2 = rigid multi-sphere seed", "int", 1, 40),
    "keep_seed_mass": Setting(False, "-", "seed mass = density x SPEC formula volume (True) "
                              "or x the model seed's (ellipsoid) volume (False); see seeds.py",
                              "bool"),
    # rolling law
    "rolling_model": Setting("constant_torque", "-", "rolling-friction law, one of "
                             "dem.contact.rolling.ROLLING_LAWS (SPEC's: 'constant_torque', the "
                             "constant directional torque)", "choice",
                             choices=tuple(ROLLING_LAWS)),
    # fidelity scales
    "mass_scale": _frac(1.0, "fidelity: fraction of seed_mass simulated"),
    "count_scale": _frac(1.0, "fidelity: fraction of the seed count simulated (the box "
                         "width is scaled with it so the fill height is kept)"),
    "shear_modulus_scale": _frac(1.0, "fidelity: factor on the seed shear modulus (< 1: "
                                 "softer seeds, larger time step)"),
    "time_step_fraction": _frac(0.2, "fidelity: time step as a fraction of the Rayleigh time "
                                "of the smallest element"),
    # settling
    "settle_speed": Setting(0.005, "m/s", "settled when the kinetic energy is below that of "
                            "every seed moving at this speed (two checks in a row)"),
    "check_interval": Setting(0.01, "s", "interval of the settling checks (and of the "
                              "test's own: lift, sink)"),
    "pour_solid_fraction": Setting(0.2, "-", "solid fraction of the loose column the seeds "
                                   "start from", hi=0.4),
    # measurement on rendered side views
    "pixel_size": Setting(2.5e-4, "m", "pixel size of the rendered side views"),
    "azimuths": Setting((0.0, 45.0, 90.0, 135.0), "deg", "viewing directions of the side views "
                        "of the pile", "floats", -360.0, 360.0, False, False),
    "apex_exclude": Setting(0.15, "-", "fraction of each flank's width left out at the apex "
                            "(crest)", lo=0.0, hi=0.5, lo_open=False, hi_open=True),
    "toe_exclude": Setting(0.15, "-", "fraction of each flank's width left out at the toe",
                           lo=0.0, hi=0.5, lo_open=False, hi_open=True),
    # performance
    "skin_factor": SKIN_FACTOR,
    "skin_steps": SKIN_STEPS,
    "sort_interval": SORT_INTERVAL,
    "threads": Setting(1, "-", "Numba threads of the run (1: runs go in parallel processes, "
                       "and OpenMP threads spin on a shared machine; None: Numba's default)",
                       "int?", 1, 4096),
}


def common(*names: str, **defaults) -> dict[str, Setting]:
    """The shared settings ``names`` (in that order), with a test's own defaults."""
    unknown = set(defaults) - set(names)
    assert not unknown, unknown
    return {k: COMMON[k].but(default=defaults[k]) if k in defaults else COMMON[k] for k in names}


def seed_settings(source: Source, population: bool = True) -> dict[str, Setting]:
    """The seed's mean axes (and, with ``population``, the volume distribution, spheres
    per seed and the mass rule) from a source study."""
    out = {
        "seed_length": Setting(source.value("seed_length"), "m", "length L of the mean seed "
                               f"({source.note('seed_length')})"),
        "seed_width": Setting(source.value("seed_width"), "m", "width W of the mean seed "
                              f"({source.note('seed_width')})"),
        "seed_thickness": Setting(source.value("seed_thickness"), "m", "thickness T of the mean "
                                  f"seed ({source.note('seed_thickness')})"),
    }
    if population:
        out.update({
            "seed_volume_mean": Setting(source.value("seed_volume_mean"), "m^3", "mean seed "
                                        "volume, normal distribution "
                                        f"({source.note('seed_volume_mean')})"),
            "seed_volume_sd": Setting(source.value("seed_volume_sd"), "m^3", "standard deviation "
                                      f"of the seed volume ({source.note('seed_volume_sd')})",
                                      lo=0.0, lo_open=False),
            **common("volume_truncate", "n_spheres", "keep_seed_mass"),
        })
    return out


def wall_settings(material: Source) -> dict[str, Setting]:
    """The device's material (``wall_*``) from its table in :mod:`dem.labtests.sources`."""
    m = material
    return {
        "wall_density": Setting(m.value("wall_density"), "kg/m^3", f"density of the device: "
                                f"{m.name}, {m.what} ({m.note('wall_density')})"),
        "wall_shear_modulus": Setting(m.value("wall_shear_modulus"), "Pa", "shear modulus of the "
                                      f"device ({m.note('wall_shear_modulus')})"),
        "wall_poisson": Setting(m.value("wall_poisson"), "-", "Poisson's ratio of the device "
                                f"({m.note('wall_poisson')})", lo=0.0, hi=0.5, lo_open=False,
                                hi_open=True),
    }


def rolling_settings(source: Source, model: str = "constant_torque") -> dict[str, Setting]:
    """The rolling law and the lever of its 'constant_torque_fixed' variant."""
    return {
        **common("rolling_model", rolling_model=model),
        "rolling_lever": Setting(source.value("rolling_lever"), "m", "lever of the "
                                 "'constant_torque_fixed' rolling law "
                                 f"({source.note('rolling_lever')})"),
    }


# (unit, meaning, lo, hi, lo_open, hi_open) of every contact and material parameter a test
# passes to run(params); their defaults come from the test's source study
_CONTACT = {
    "restitution_seed_seed": ("-", "coefficient of restitution seed-seed", 0.0, 1.0, True, False),
    "friction_seed_seed": ("-", "sliding (static) friction seed-seed", 0.0, None, False, False),
    "rolling_friction_seed_seed": ("-", "rolling friction seed-seed", 0.0, None, False, False),
    "restitution_seed_wall": ("-", "coefficient of restitution seed-wall", 0.0, 1.0, True, False),
    "friction_seed_wall": ("-", "sliding (static) friction seed-wall", 0.0, None, False, False),
    "rolling_friction_seed_wall": ("-", "rolling friction seed-wall", 0.0, None, False, False),
    "seed_shear_modulus": ("Pa", "shear modulus of the seed", 0.0, None, True, False),
    "seed_poisson": ("-", "Poisson's ratio of the seed", 0.0, 0.5, False, True),
    "seed_density": ("kg/m^3", "density of the seed (mass = density x model seed volume)",
                     0.0, None, True, False),
    "bond_normal_stiffness": ("N/m^3", "bond normal stiffness per unit area", 0.0, None, True, False),
    "bond_shear_stiffness": ("N/m^3", "bond shear stiffness per unit area", 0.0, None, True, False),
    "bond_normal_strength": ("Pa", "bond critical normal (tensile) stress", 0.0, None, True, False),
    "bond_shear_strength": ("Pa", "bond critical shear stress", 0.0, None, True, False),
    "bond_radius": ("m", "bonded-disk radius R_B of a parallel bond", 0.0, None, True, False),
}
CONTACT_PARAMETERS = ("restitution_seed_seed", "friction_seed_seed", "rolling_friction_seed_seed",
                      "restitution_seed_wall", "friction_seed_wall", "rolling_friction_seed_wall",
                      "seed_shear_modulus", "seed_poisson", "seed_density")


def contact_settings(source: Source, names=CONTACT_PARAMETERS, **meanings) -> dict[str, Setting]:
    """Settings for the contact and material parameters ``names`` a test passes to
    ``run(params)``, their defaults from ``source``; ``meanings`` rewords some."""
    out = {}
    for k in names:
        u, m, lo, hi, lo_open, hi_open = _CONTACT[k]
        m = meanings.get(k, m)
        out[k] = Setting(source.value(k), u, f"{m} ({source.note(k)})", "float", lo, hi,
                         lo_open, hi_open)
    return out


def contact_setting_specs(defaults: dict) -> dict:
    """Contact settings with the given defaults (no source named): for a test outside the
    source studies."""
    return {k: Setting(defaults[k], u, m, "float", lo, hi, lo_open, hi_open)
            for k, (u, m, lo, hi, lo_open, hi_open) in _CONTACT.items() if k in defaults}


def check_axes(test: str, s: dict):
    """The seed's length is its longest axis (tests without a volume distribution; a seed
    model with one checks W >= T too, see :class:`dem.labtests.seeds.SeedModel`)."""
    if s["seed_width"] > s["seed_length"] or s["seed_thickness"] > s["seed_length"]:
        raise DemInputError(f"{test}: seed_length = {s['seed_length']!r} m must be the longest "
                            f"axis (width {s['seed_width']!r} m, thickness "
                            f"{s['seed_thickness']!r} m)")


def add_seed_and_wall(sim, s: dict, wall_name: str):
    """The seed's and the device's materials and their two interactions, from a test's
    resolved settings (``seed_*`` with ``shear_modulus_scale``, ``wall_*``, the seed-seed and
    seed-wall contact parameters, ``rolling_model``, ``rolling_lever``); returns (seed, wall)."""
    seed = sim.add_material("seed", density=s["seed_density"],
                            shear_modulus=s["seed_shear_modulus"] * s["shear_modulus_scale"],
                            poisson=s["seed_poisson"])
    wall = sim.add_material(wall_name, density=s["wall_density"],
                            shear_modulus=s["wall_shear_modulus"], poisson=s["wall_poisson"])
    sim.set_interaction(seed, seed, restitution=s["restitution_seed_seed"],
                        friction=s["friction_seed_seed"],
                        rolling_friction=s["rolling_friction_seed_seed"],
                        rolling_model=s["rolling_model"], rolling_lever=s["rolling_lever"])
    sim.set_interaction(seed, wall, restitution=s["restitution_seed_wall"],
                        friction=s["friction_seed_wall"],
                        rolling_friction=s["rolling_friction_seed_wall"],
                        rolling_lever=s["rolling_lever"])
    return seed, wall


def sort_while_running(sim, interval: float):
    """Renumber sim's particles spatially every `interval` s of simulated time (0: never)."""
    if interval > 0:
        sim.add_recorder(interval, lambda sm: sm.sort_spatially())


# --------------------------------------------------------------------------------------
# documentation

def _fmt(v) -> str:
    if isinstance(v, tuple):
        return ", ".join(_fmt(x) for x in v)
    if isinstance(v, float):
        return f"{v:.6g}"
    return repr(v) if isinstance(v, str) else str(v)


def markdown(cls) -> str:
    """The settings and presets of a lab-test class as Markdown tables."""
    lines = [f"#### `{cls.name}`: `{cls.__name__}` settings", "",
             "| setting | default | unit | meaning |", "|---|---|---|---|"]
    for k, sp in cls.SETTINGS.items():
        lines.append(f"| `{k}` | {_fmt(sp.default)} | {sp.unit} | {sp.meaning} |")
    lines += ["", "| preset | settings |", "|---|---|"]
    for name, preset in cls.PRESETS.items():
        body = ", ".join(f"`{k}` = {_fmt(v)}" for k, v in preset.items()) or "the defaults"
        lines.append(f"| `{name}` | {body} |")
    return "\n".join(lines) + "\n"


def labtests_markdown() -> str:
    """The tables of all four lab tests, as docs/labtests.md holds them."""
    from dem.labtests import CompressionTest, CylinderLift, DropTest, SeedBox

    return "\n".join(markdown(c) for c in (CylinderLift, SeedBox, DropTest, CompressionTest))

