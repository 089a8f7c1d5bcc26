"""The source studies' numbers the lab tests default to, each with where it comes from.

One table per source study (the studies of ``docs/sources.md``) and one per device material.
Every lab test takes its defaults from here: the seed's axes and volume distribution, its
density, the contact parameters and the device's material.  A value the source does not give
(the middle of a published range, an engine limit) says so in its ``source``.

Which density each seed model gets.  Study A measured 954 kg/m^3 and raised the density of
its own DEM seed, 440 bonded spheres of 0.35 mm filling about 90 % of the seed's contour, to
1063 kg/m^3 so that the spheres carry the seed's mass.  1063 belongs to that sphere fill:

* the cylinder lift's rigid multi-sphere seeds and the seed box's get their mass from the
  model seed's volume, the ellipsoid of the axes, which is the seed's own volume
  (:mod:`dem.labtests.seeds`): they take the measured 954 (979.3 for Study B), no
  compensation;
* the compression test's bonded seed has voids between its elements: it takes the measured
  954 as ``seed_real_density`` and compensates it itself (the element density follows from
  the mass 954 x the shape's volume, as Study A did);
* the drop test's seed is one solid sphere of the formula volume: the measured 954 (with
  1063 the sphere would be 11 % heavier than the seed its volume stands for).  Its responses
  hardly depend on it: with the damping of docs/sources.md the restitution of a sphere is the
  input restitution whatever its mass; only the contact duration and the overlap change
  (as m^0.4), and with them the tiny impulse of gravity during the contact.
"""
from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Fact", "Source", "STUDY_A", "STUDY_B", "STEEL", "PLEXIGLASS"]

@dataclass(frozen=True)
class Fact:
    """A default value (SI) and where it comes from."""

    value: object
    source: str


@dataclass(frozen=True)
class Source:
    """The numbers of one source study (or one device material), by setting name."""

    name: str
    what: str
    cite: str
    facts: dict

    def value(self, key: str):
        return self.facts[key].value

    def values(self, *keys: str) -> dict:
        """name -> value of the given keys (all when none are given)."""
        return {k: self.facts[k].value for k in (keys or self.facts)}

    def note(self, key: str) -> str:
        """'<where>: <source>', for a setting's meaning."""
        return f"{self.cite}: {self.facts[key].source}"


STUDY_A = Source("Study A", "bare cotton seed (Xinluzao 84) on steel",
                 "Study A, docs/sources.md", {
    # the seed, measured in the lab
    "seed_length": Fact(9.32e-3, "length L, mean of 100 seeds"),
    "seed_width": Fact(5.00e-3, "width W, mean of 100 seeds"),
    "seed_thickness": Fact(4.57e-3, "thickness T, mean of 100 seeds"),
    "seed_volume_mean": Fact(75.13e-9, "volume by the study's formula, mean"),
    "seed_volume_sd": Fact(9.56e-9, "volume by the study's formula, sd"),
    "seed_density": Fact(954.0, "density by water displacement (the seed models' "
                         "density: see dem/labtests/sources.py)"),
    "model_density": Fact(1063.0, "density of the study's 440-sphere bonded seed "
                          "(not a default: the compression test compensates 954 itself)"),
    "seed_shear_modulus": Fact(1.32e7, "modulus 13.2 MPa, taken as the shear modulus"),
    "seed_poisson": Fact(0.19, "Poisson's ratio"),
    # contacts: seed-seed calibrated by the study, seed-steel measured
    "restitution_seed_seed": Fact(0.207, "the Box-Behnken optimum A"),
    "friction_seed_seed": Fact(0.388, "the Box-Behnken optimum B"),
    "rolling_friction_seed_seed": Fact(0.195, "middle of the range of C "
                                       "(0.13-0.26; no effect on its angle)"),
    "restitution_seed_wall": Fact(0.46, "against steel, free drop from 150 mm"),
    "friction_seed_wall": Fact(0.51, "sliding friction against steel"),
    "rolling_friction_seed_wall": Fact(0.21, "rolling friction against steel"),
    # parallel bonds of the study's DEM seed (H read as the bonded-disk radius; see
    # dem/labtests/compression.py)
    "bond_normal_stiffness": Fact(1.25e9, "crushing optimum D"),
    "bond_shear_stiffness": Fact(7.57e8, "crushing optimum E"),
    "bond_normal_strength": Fact(4.5e6, "middle of the range of F (3e6-6e6)"),
    "bond_shear_strength": Fact(3.0e6, "middle of the range of G (2e6-4e6)"),
    "bond_radius": Fact(0.727e-3, "crushing optimum H, as the bonded-disk radius"),
    "element_radius": Fact(0.35e-3, "sphere radius of the study's DEM seed"),
    "rolling_lever": Fact(0.35e-3, "the element radius of the study's DEM seed"),
    # the devices
    "drop_height": Fact(0.15, "free-drop height"),
    "cylinder_diameter": Fact(0.050, "stacking cylinder, inner diameter"),
    "cylinder_height": Fact(0.150, "stacking cylinder, height"),
    "seed_mass": Fact(0.100, "seed poured into the cylinder"),
    "lift_speed": Fact(0.05, "cylinder lift speed"),
    "platen_speed": Fact(1.0e-3, "the study's simulation (1 mm/min in the lab)"),
    "crush_displacement": Fact(2.0e-3, "crushing force taken at 2 mm"),
})

STUDY_B = Source("Study B", "coated cotton seed (Zhongmian-96A) on plexiglass",
                 "Study B, docs/sources.md", {
    "seed_length": Fact(9.04e-3, "length L, mean of 200 seeds"),
    "seed_width": Fact(4.66e-3, "width W, mean of 200 seeds"),
    "seed_thickness": Fact(4.06e-3, "thickness T, mean of 200 seeds"),
    "seed_volume_mean": Fact(59.15e-9, "volume by Study A's formula, mean"),
    "seed_volume_sd": Fact(7.69e-9, "volume by Study A's formula, sd"),
    "seed_density": Fact(979.3, "density"),
    # the screening centre (level 0) of X1..X8
    "seed_poisson": Fact(0.30, "screening centre of X1"),
    "seed_shear_modulus": Fact(9.0e6, "screening centre of X2"),
    "restitution_seed_wall": Fact(0.40, "screening centre of X3 (seed-plexiglass)"),
    "friction_seed_wall": Fact(0.50, "screening centre of X4"),
    "rolling_friction_seed_wall": Fact(0.25, "screening centre of X5"),
    "restitution_seed_seed": Fact(0.40, "screening centre of X6"),
    "friction_seed_seed": Fact(0.30, "screening centre of X7"),
    "rolling_friction_seed_seed": Fact(0.09, "screening centre of X8"),
    "rolling_lever": Fact(0.35e-3, "none given (no seed model); Study A's element radius"),
    "n_seeds": Fact(5272, "seeds of the study's DEM"),
    "box_length": Fact(0.150, "seed box length"),
    "box_width": Fact(0.050, "seed box width"),
    "box_height": Fact(0.200, "seed box height"),
    "disk_diameter": Fact(0.062, "disk inner diameter"),
    "rim_height": Fact(0.020, "disk rim height"),
})

# Steel is not in the sources: a structural steel's handbook values.
STEEL = Source("steel", "the plates, cylinder and platen of Study A's devices",
               "not in the sources", {
    "wall_density": Fact(7800.0, "handbook value of structural steel"),
    "wall_shear_modulus": Fact(7.9e10, "handbook value of structural steel"),
    "wall_poisson": Fact(0.30, "handbook value of structural steel"),
})

PLEXIGLASS = Source("plexiglass", "Study B's box, funnel and disk",
                    "Study B, docs/sources.md", {
    "wall_density": Fact(1180.0, "device walls"),
    "wall_shear_modulus": Fact(1.77e8, "device walls"),
    # the source gives 0.5; the engine takes nu < 0.5, and 0.499 changes E* of a seed-wall
    # contact by < 0.1 %
    "wall_poisson": Fact(0.499, "0.5 (the engine needs < 0.5)"),
})
