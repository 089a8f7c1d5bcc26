"""Single-seed compression (crushing) test: a bonded seed between a plate and a platen.

The lab (Study A, docs/sources.md): one seed lies on a steel plate and is compressed at
1 mm/min; the force at 2 mm displacement is the crushing force, 71.1 N (mean of 20).  The
source's simulation: the seed contour filled with 440 spheres of 0.35 mm bonded by
parallel bonds, a flat platen moving down at 1 mm/s; 70.8 N at its calibrated optimum
(D = 1.25e9 N/m^3, E = 7.57e8 N/m^3, H = 0.727 mm).

The virtual test
----------------
1. Seed: :func:`dem.bonded.build_bonded_seed` fills the seed's ellipsoid (L x W x T, or a
   closed STL contour) with elements of ``element_radius`` (fcc by default: 459 elements for
   Study A's axes, the model 9.45 x 5.15 x 4.70 mm), bonds between elements closer than the
   formation distance (default 2 r x 1.05: touching elements, 2243 bonds), element density
   compensated to keep the real seed's mass (954 kg/m^3 x the shape's volume).
2. Orientation: ``flat`` (default) puts the thickness T vertical: the seed lies on its broad
   face, as it rests on the lab's plate, and the platen compresses its thickness (4.57 mm;
   2 mm is then 44 % of it).  ``side`` compresses the width, ``end`` the length.  The lowest
   element touches the plate; the platen starts touching the highest.
3. Platen: a plane moving down at ``platen_speed`` to ``final_displacement``; displacement is
   counted from first contact.  The force is the platen's (the support plate's is recorded
   too: in a quasi-static test they agree).  Every point of the recorded curve is the mean
   of about 25 samples over ``curve_resolution`` of travel.
4. Time step: the smaller of ``time_step_fraction`` of the Rayleigh time and
   ``bond_step_fraction`` of the critical step of the bonds and of the Hertz-Mindlin
   contacts at the overlaps reached, re-checked every 0.25 curve intervals of travel.  The
   Rayleigh time assumes small overlaps: compressed by 40 % the contacts of a close packing
   are stiffer than the bonds, and 20 % of the Rayleigh time is then unstable (measured:
   the kinetic energy grew by four orders of magnitude and bonds broke from the noise).

Responses (named numbers; N, mm): ``crushing_force`` (N, the curve at
``crush_displacement``, 2 mm), ``peak_force`` (N) and ``peak_displacement_mm``,
``failure_force`` (N) and ``failure_displacement_mm`` at the first major failure (defined
as the peak before the first point where the curve falls more than ``failure_drop``, 10 %,
below its running maximum; NaN if it never does), ``stiffness_n_per_mm`` (secant at 10 % of
the crush displacement), ``bonds_broken_at_crush`` (count), ``bonds_broken_fraction`` (at
the end), ``kinetic_energy_ratio`` (the quasi-static check: the largest ratio of the seed's
kinetic energy to the platen's work so far, after the first 10 % of travel; reported with
every result, flagged in ``info["quasi_static"]`` when below 0.01).  Curves:
``force_displacement`` (m, N), ``support_force``, ``bonds_broken`` (m, count),
``kinetic_energy`` (m, J).

Which "bond radius" Study A's H is
----------------------------------
The source's H (0.4-0.8 mm, above the 0.35 mm element radius) can be the bonded-disk
radius R_B (A = pi R_B^2 of the parallel bond) or a contact radius: bonds formed between
elements whose contact spheres of radius H overlap (centre distance < 2H).  Both are
parameters here (``bond_radius``; ``bond_formation_distance`` or ``bond_contact_radius``).
Study A's numbers map to the **bonded-disk radius** (``bond_radius`` = H, bonds between
touching elements), for three reasons:

* D, E, F, G, H are the five inputs of the commercial package's parallel-bond model, in its
  order: normal and shear stiffness per unit area, critical normal and shear stress, bonded
  disk radius.  A contact radius belongs to the particle definition, not to the bond law.
* The trend (``benchmarks/crush_trends.py``: 459 fcc elements, 50 mm/s, the design's
  centre D = 1.05e9, E = 7.5e8 N/m^3).  The source's force grows smoothly and ever more
  slowly with H: 52.6, 65.0, 73.3 N at H = 0.4, 0.6, 0.8 mm on its fitted response surface
  (the coded quadratic term is negative).  Read as the disk radius, ours is 44.4, 66.6,
  90.0 N: smooth and monotonic, right at the centre, steeper than the source's.  Read as a
  contact radius (R_B = r), a formation distance adds whole shells of neighbours: 39.3,
  52.0, 168.8 N (2243, 3255, 12001 bonds), a jump where the third to fifth shells (1.21,
  1.40, 1.57 mm) enter; in any packing the bond count grows like (2H)^3, a convex trend.
* The magnitude: at the optimum (D = 1.25e9, E = 7.57e8, H = 0.727 mm) the disk reading
  gives 85.0 N (1 mm/s, real masses) against the source's 70.8 N; the contact reading
  about 132 N.

Against it: a disk of 0.727 mm between spheres of 0.35 mm is physically odd (a bond wider
than the spheres it joins, stiff in bending as R_B^4); the package accepts it, and the
numbers point to it.

Our result against the source's
-------------------------------
At the optimum, full resolution, 1 mm/s: 85.0 N at 2 mm (the source: 70.8 N in its DEM,
71.1 N in the lab; benchmarks/bench_crush.py), not tuned.  The curve rises and stiffens
(5.0, 11.8, 19.4, 27.1, 35.2, 49.0, 66.2, 85.0 N every 0.25 mm) and does not break: with
F, G mid-range the largest bond stress at 2 mm is 7 % of its strength (a bond stretched
alone breaks at sigma_c / S_n = 3.6 mm of extension, whatever R_B).  So the crushing force
at 2 mm is an elastic response: Hertz contacts between elements overlapping by up to
0.25 mm (of 0.7 mm diameters), confined by the bonds (without bonds the fill is squeezed
out sideways and carries nothing).  Why 85 and not 71 N, what we know moves it:

* the modulus: SPEC's 13.2 MPa taken as the shear modulus gives 85.0 N; taken as Young's
  modulus (G = 5.55 MPa) 56.3 N (50 mm/s).  The source's value lies between;
* the fill: our 459 fcc elements in the ellipsoid (model 9.45 x 5.15 x 4.70 mm) against
  the source's 440 in a scanned contour whose thickness we do not know; the force is
  resolution dependent at fixed R_B (elements of 0.7 mm: 54 N);
* the rolling law (type C here, where SPEC names type A: below) and the contact law beside
  the bonds (ours: Hertz-Mindlin acts in parallel, as the package documents for its bonding
  model).

Parameters (``run(params)``, SI): the bond_* names of :data:`dem.labtests.base.PARAMETERS`,
the seed-seed and seed-wall restitution, friction and rolling friction, the seed's shear
modulus (SPEC's 13.2 MPa is taken as the shear modulus), Poisson's ratio and the element
density.  Defaults: :data:`DEFAULTS` (Study A's optimum, F and G at the middle of their
ranges, contact parameters of SPEC).

Rolling friction: the default rolling law here is ``"epsd"`` (type C), not SPEC's constant
torque (type A).  A crushed seed is a quasi-static close packing whose elements barely
turn, and epsd has an elastic part: its torque grows with the relative rotation, where
type A's mu_r F_n R has none and is set-valued at zero spin.  The integrator applies type
A as Coulomb friction on rolling, summed over a body's contacts against its rotation and at
most stopping it within a half step (:func:`dem.contact.rolling.constant_torque`; an
element is a particle of its own, so its lever R is its radius, as with
``constant_torque_member``; ``constant_torque_effective`` takes the contact's R* and
``constant_torque_fixed`` the ``rolling_lever``).  With "epsd" and with no
rolling friction the force at 2 mm is the same (85.0 and 84.8 N): rolling resistance hardly
matters in this test.  ``benchmarks/bench_crush.py --rolling-model constant_torque`` runs
the benchmark with type A.
"""
from __future__ import annotations

import math
import time as _time

import numpy as np

from dem.bonded import Ellipsoid, MeshShape, build_bonded_seed, PACKINGS
from dem.errors import DemInputError
from dem.labtests.base import LabResult
from dem.labtests.settings import (
    CONTACT_PARAMETERS,
    Setting,
    SettingsMixin,
    check_axes,
    common,
    contact_settings,
    rolling_settings,
    seed_settings,
    wall_settings,
)
from dem.labtests.sources import STEEL, STUDY_A
from dem.simulation import Simulation
from dem.walls import Plane

__all__ = ["CompressionTest", "DEFAULTS", "ORIENTATIONS", "SETTINGS", "PRESETS"]

TOUCHING = 1.05            # default formation distance / (2 r)

# which seed axis is vertical (compressed): flat = thickness (the seed lies on its broad
# face, as on the lab's plate), side = width, end = length
ORIENTATIONS = {"flat": 2, "side": 1, "end": 0}

_BONDS = ("bond_normal_stiffness", "bond_shear_stiffness", "bond_normal_strength",
          "bond_shear_strength", "bond_radius")
_SEED = tuple(k for k in CONTACT_PARAMETERS if k != "seed_density")
# accepted without a fixed default: the formation distance (centre distance below which
# bonds form; default 2 r (1 + 0.05), touching elements) or instead the contact radius
# (formation distance = 2 x contact radius, the other reading of H), and the element density
# (default: density compensation of seed_real_density)
_OPTIONAL = ("bond_formation_distance", "bond_contact_radius", "seed_density")

SETTINGS: dict[str, Setting] = {
    "element_radius": Setting(STUDY_A.value("element_radius"), "m", "radius of the bonded "
                              f"elements ({STUDY_A.note('element_radius')})"),
    "packing": Setting("fcc", "-", "packing of the elements (see dem.bonded)", "choice",
                       choices=PACKINGS),
    **seed_settings(STUDY_A, population=False),
    "shape_stl": Setting(None, "-", "a closed STL surface of the seed instead of the "
                         "ellipsoid (x along its length, z its thickness)", "str?"),
    "stl_scale": Setting(1.0e-3, "m", "factor from the STL's unit to metres"),
    "orientation": Setting("flat", "-", "compressed axis: flat = the thickness (the seed lies "
                           "on its broad face), side = the width, end = the length", "choice",
                           choices=tuple(ORIENTATIONS)),
    "platen_speed": Setting(STUDY_A.value("platen_speed"), "m/s", "platen speed "
                            f"({STUDY_A.note('platen_speed')})", hi=10.0),
    "crush_displacement": Setting(STUDY_A.value("crush_displacement"), "m", "the displacement "
                                  "whose force is crushing_force "
                                  f"({STUDY_A.note('crush_displacement')})"),
    "final_displacement": Setting(2.0e-3, "m", "platen travel at the end (>= "
                                  "crush_displacement, < 95 % of the seed's height)"),
    **common("time_step_fraction"),
    "bond_step_fraction": Setting(0.8, "-", "the step is at most this fraction of the "
                                  "critical step of the bonds and of the contacts at the "
                                  "overlaps reached", hi=1.0),
    "bond_damping": Setting(0.0, "-", "viscous damping ratio of the bond springs (0 = SPEC's "
                            "elastic law)", lo=0.0, hi=1.0, lo_open=False),
    # the measured density: the elements' density is compensated from it (the bonded fill
    # has voids), as Study A raised 954 to 1063 kg/m^3 for its 440 spheres
    "seed_real_density": Setting(STUDY_A.value("seed_density"), "kg/m^3", "density of the "
                                 "real seed; the elements get rho V / (n 4/3 pi r^3) unless "
                                 f"seed_density is given ({STUDY_A.note('seed_density')})"),
    "seed_volume": Setting(None, "m^3", "volume of the real seed for the compensation (None: "
                           "the shape's)", "float?"),
    "density_scaling": Setting(1.0, "-", "fidelity: mass scaling factor on the elements' "
                               "density (gravity / the same factor keeps the seed's weight); "
                               "1 = real masses", lo=1.0, hi=1e8, lo_open=False),
    **wall_settings(STEEL),
    # "epsd" (type C, with an elastic part) in a quasi-static close packing, where SPEC names
    # type A "constant_torque" (see the module docstring)
    **rolling_settings(STUDY_A, model="epsd"),
    "seed_volume_cv": Setting(0.0, "-", "relative sd of the seed's volume (0: every run "
                              "crushes the seed of the mean axes)", lo=0.0, hi=0.3,
                              lo_open=False),
    "curve_resolution": Setting(2.0e-5, "m", "displacement step of the recorded curve (at "
                                "most 10 % of final_displacement)"),
    "failure_drop": Setting(0.1, "-", "a force drop of this fraction below the running peak "
                            "is a major failure", hi=1.0, hi_open=True),
    "gravity": Setting(9.81, "m/s^2", "gravity, downwards (0: none)", lo=0.0, lo_open=False,
                       hi=100.0),
    **common("threads"),
    **contact_settings(STUDY_A, _SEED + _BONDS,
                       bond_radius="bonded-disk radius R_B of a parallel bond (Study A's H)"),
    "bond_formation_distance": Setting(None, "m", "bonds form between elements whose centres "
                                       "are closer (None: 2 x 1.05 element radii, touching)",
                                       "float?"),
    "bond_contact_radius": Setting(None, "m", "instead of bond_formation_distance: half of it "
                                   "(the contact-radius reading of a 'bond radius')", "float?"),
    "seed_density": Setting(None, "kg/m^3", "density of the elements (None: compensated from "
                            "seed_real_density)", "float?"),
}

# Study A's defaults of the run's parameters (seed_density and the formation distance have
# none: they follow from seed_real_density and the element radius)
DEFAULTS: dict[str, float] = {k: SETTINGS[k].default for k in _BONDS + _SEED}

PRESETS: dict[str, dict] = {
    "full": {},
    # mass scaling, the usual quasi-static speed-up: the run is several times shorter while the
    # kinetic energy stays a negligible share of the platen's work, so the force at 2 mm does
    # not move (the check: benchmarks/bench_crush.py, docs/performance.md);
    # studies/cottonseed_crush.yaml runs so
    "reduced": {"density_scaling": 100.0},
}


class CompressionTest(SettingsMixin):
    """Virtual uniaxial compression of one bonded seed between a steel plate and a platen.

    ``CompressionTest(fidelity="full", **settings)``: every entry of :data:`SETTINGS` (SI; a
    study may type them with unit suffixes, ``platen_speed_mm_s: 1``); ``fidelity="reduced"``
    is mass scaling by 100 (:data:`PRESETS`).  The parameters of :attr:`parameters` are
    settings too: their values are those a run takes when its ``params`` leave them out.
    Among the settings:

    element_radius: radius of the bonded elements (m), Study A 0.35 mm.
    packing: "fcc", "hcp" or "random" (see :mod:`dem.bonded`).
    seed_length, seed_width, seed_thickness: the ellipsoid's axes (m), Study A's means.
    shape_stl, stl_scale: a closed STL surface of the seed instead of the ellipsoid, and the
        factor from its unit to metres (0.001 for mm); x along its length, z its thickness.
    orientation: "flat" (the thickness is compressed: the seed lies on its broad face),
        "side" (the width), "end" (the length).
    platen_speed: m/s, > 0 (source: 1 mm/s in its simulation, 1 mm/min in the lab).
    crush_displacement: the displacement whose force is ``crushing_force`` (m), 2 mm.
    final_displacement: platen travel at the end (m), >= crush_displacement.
    time_step_fraction: step as a fraction of the Rayleigh time, (0, 1]; the step is also
        at most bond_step_fraction (0, 1] (default 0.8) of the estimated critical step of the
        bonds and of the contacts at the overlaps reached (the estimate is conservative, and
        below it the force at 2 mm does not depend on the fraction: docs/engine.md, bonds).
    bond_damping: viscous damping ratio of the bond springs, [0, 1] (0 = SPEC's elastic law).
    seed_real_density (kg/m^3), seed_volume (m^3 or None = the shape's): density
        compensation; the elements get rho V / (n 4/3 pi r^3) unless the parameter
        ``seed_density`` gives their density.
    density_scaling: mass scaling factor (>= 1) on the elements' density, a speed-up for
        quasi-static runs (the step grows as its square root); 1 = real masses.  Gravity is
        divided by the same factor, so that the seed keeps its real weight: only inertia is
        scaled, and the quasi-static check (kinetic energy / platen work) bounds its effect.
    wall_density, wall_shear_modulus, wall_poisson: the plate and platen (steel).
    rolling_model: rolling law, default "epsd" (type C, elastic-plastic; SPEC's type A
        "constant_torque" has no elastic part: see the module docstring).
    seed_volume_cv: relative sd of the seed's volume, [0, 0.3] (0: every run crushes the
        seed of the mean axes); > 0: each run's seed is scaled as :meth:`seed_scale` draws.
    curve_resolution: displacement step of the recorded curve (m); each point is the mean
        of the platen force over its interval.
    failure_drop: a force drop of this fraction below the running peak is a "major failure".
    gravity: m/s^2 downwards (9.81; 0 to leave it out).
    threads: Numba threads (default 1).
    """

    name = "compression"
    parameters = tuple(DEFAULTS) + _OPTIONAL
    responses = ("crushing_force", "peak_force", "peak_displacement_mm", "failure_force",
                 "failure_displacement_mm", "stiffness_n_per_mm", "bonds_broken_at_crush",
                 "bonds_broken_fraction", "kinetic_energy_ratio")
    response_units = {"crushing_force": "N", "peak_force": "N", "peak_displacement_mm": "mm",
                      "failure_force": "N", "failure_displacement_mm": "mm",
                      "stiffness_n_per_mm": "N/mm", "bonds_broken_at_crush": "-",
                      "bonds_broken_fraction": "-", "kinetic_energy_ratio": "-"}

    SETTINGS = SETTINGS
    PRESETS = PRESETS

    def __init__(self, fidelity: str | dict = "full", **settings):
        s = self._resolve(fidelity, settings)
        for k, v in s.items():
            if k not in self.parameters:
                setattr(self, k, v)
        if s["shape_stl"] is None:
            check_axes(self.name, s)
            self.shape = Ellipsoid(s["seed_length"], s["seed_width"], s["seed_thickness"])
        else:
            self.shape = MeshShape.from_stl(s["shape_stl"], s["stl_scale"])
        self._stl_scale = s["stl_scale"]
        if self.final_displacement < self.crush_displacement * (1 - 1e-12):
            raise DemInputError(
                f"{self.name}: final_displacement = {self.final_displacement!r} m must be >= "
                f"crush_displacement = {self.crush_displacement!r} m")
        height = float(np.ptp(self.shape.bounds, axis=0)[ORIENTATIONS[self.orientation]])
        if self.final_displacement >= 0.95 * height:
            raise DemInputError(
                f"{self.name}: final_displacement = {self.final_displacement!r} m must be below "
                f"95 % of the seed's height in the compressed direction ({height:.4g} m)")
        if self.curve_resolution > 0.1 * self.final_displacement:
            raise DemInputError(
                f"{self.name}: curve_resolution = {self.curve_resolution!r} is outside the "
                f"allowed range (0, {0.1 * self.final_displacement:.6g}] m (10 % of "
                "final_displacement)")
        self._seeds: dict = {}
        # fail early on a radius that cannot fill the shape
        self.bonded_seed(2.0 * TOUCHING * self.element_radius, seed=0)

    def __repr__(self):
        return (f"CompressionTest({self.shape.describe()}, elements {1e3 * self.element_radius:g} "
                f"mm {self.packing}, {self.orientation}, platen {1e3 * self.platen_speed:g} mm/s "
                f"to {1e3 * self.final_displacement:g} mm)")

    # ------------------------------------------------------------------ set-up
    def seed_scale(self, seed: int) -> float:
        """Linear scale of this run's seed: 1 when ``seed_volume_cv`` is 0, else
        cbrt(V / V_mean) with V / V_mean - 1 normal of sd ``seed_volume_cv`` truncated at 3
        sd, drawn from `seed`.  The lab crushes 20 different seeds; their sizes spread as
        the measured volumes do (Study A: 9.56 / 75.13 = 0.127), and with them the force."""
        if self.seed_volume_cv == 0.0:
            return 1.0
        rng = np.random.default_rng(np.random.SeedSequence([int(seed), 7001]))
        while True:
            eps = rng.standard_normal()
            if abs(eps) <= 3.0:
                return float(np.cbrt(1.0 + self.seed_volume_cv * eps))

    def _shape(self, scale: float):
        if scale == 1.0:
            return self.shape
        if self.shape_stl is not None:
            return MeshShape.from_stl(self.shape_stl, self._stl_scale * scale)
        return Ellipsoid(self.shape.length * scale, self.shape.width * scale,
                         self.shape.thickness * scale)

    def bonded_seed(self, formation_distance: float, seed: int = 0):
        """The packed, bonded seed (a :class:`dem.bonded.BondedSeed`, in the seed's frame)
        for a formation distance (m); `seed` draws the random packing and the seed's size
        (:meth:`seed_scale`); a lattice of a seed of the mean size ignores it."""
        scale = self.seed_scale(seed)
        key = (round(formation_distance / self.element_radius, 12),
               int(seed) if self.packing == "random" or scale != 1.0 else 0)
        if len(self._seeds) > 64:
            self._seeds.clear()
        if key not in self._seeds:
            r = self.element_radius
            if formation_distance < 2.0 * r * 0.99 and self.packing != "random":
                raise DemInputError(
                    f"{self.name}: bond formation distance {formation_distance:.4g} m "
                    f"(contact radius {0.5 * formation_distance:.4g} m) forms no bond between "
                    f"elements of radius {r:.4g} m; it must be >= {2 * r * 0.99:.4g} m "
                    f"(contact radius >= {r * 0.99:.4g} m)")
            self._seeds[key] = build_bonded_seed(
                self._shape(scale), r, self.packing, seed_density=self.seed_real_density,
                seed_volume=None if self.seed_volume is None else self.seed_volume * scale ** 3,
                formation_distance=formation_distance, seed=int(seed))
        return self._seeds[key]

    def _placed_centres(self, bs):
        """Element centres in the world: turned to the orientation, lowest element touching
        the plate z = 0, centred on the z axis."""
        ax = ORIENTATIONS[self.orientation]
        if ax == 2:
            P = bs.centres.copy()
        elif ax == 1:        # width vertical: (x, y, z) -> (x, -z, y)
            P = bs.centres[:, [0, 2, 1]] * np.array([1.0, -1.0, 1.0])
        else:                # length vertical: (x, y, z) -> (-z, y, x)
            P = bs.centres[:, [2, 1, 0]] * np.array([-1.0, 1.0, 1.0])
        P[:, :2] -= P[:, :2].mean(axis=0)
        P[:, 2] += self.element_radius - P[:, 2].min()
        return P

    # ------------------------------------------------------------------ run
    def run(self, params: dict | None = None, seed: int = 0) -> LabResult:
        """Compress the seed once.  ``params`` (SI, names of :attr:`parameters`) override
        :data:`DEFAULTS`; ``seed`` draws the random packing (lattices are deterministic).

        Returns responses (see the module docstring): crushing_force (N, at
        crush_displacement), peak_force (N), peak_displacement_mm, failure_force (N) and
        failure_displacement_mm (NaN if no major failure), stiffness_n_per_mm (secant at 10 %
        of the crush displacement), bonds_broken_at_crush and
        bonds_broken_fraction (at the end), kinetic_energy_ratio (quasi-static check);
        curves "force_displacement" (m, N), "support_force" (m, N), "bonds_broken" (m,
        count), "kinetic_energy" (m, J); info: run facts."""
        t_start = _time.perf_counter()
        p, _ = self._run_settings(params)
        if p["bond_formation_distance"] is not None and p["bond_contact_radius"] is not None:
            raise DemInputError(
                f"{self.name}: give bond_formation_distance (centre distance) or "
                "bond_contact_radius (half of it), not both")
        r = self.element_radius
        if p["bond_formation_distance"] is not None:
            fd = p["bond_formation_distance"]
        elif p["bond_contact_radius"] is not None:
            fd = 2.0 * p["bond_contact_radius"]
        else:
            fd = 2.0 * TOUCHING * r
        rb = p["bond_radius"]
        bs = self.bonded_seed(fd, seed)
        rho_e = p["seed_density"] if p["seed_density"] is not None else bs.element_density
        rho_sim = rho_e * self.density_scaling

        # mass scaling scales inertia only: gravity / factor keeps the seed's real weight
        sim = Simulation(gravity=(0.0, 0.0, -self.gravity / self.density_scaling),
                         threads=self.threads)
        mseed = sim.add_material("seed", density=rho_sim, shear_modulus=p["seed_shear_modulus"],
                                 poisson=p["seed_poisson"])
        mwall = sim.add_material("steel", density=self.wall_density,
                                 shear_modulus=self.wall_shear_modulus, poisson=self.wall_poisson)
        sim.set_interaction(mseed, mseed, restitution=p["restitution_seed_seed"],
                            friction=p["friction_seed_seed"],
                            rolling_friction=p["rolling_friction_seed_seed"],
                            rolling_model=self.rolling_model, rolling_lever=self.rolling_lever)
        sim.set_interaction(mseed, mwall, restitution=p["restitution_seed_wall"],
                            friction=p["friction_seed_wall"],
                            rolling_friction=p["rolling_friction_seed_wall"],
                            rolling_lever=self.rolling_lever)
        P = self._placed_centres(bs)
        idx = sim.add_spheres(mseed, positions=P, radii=r)
        bond = dict(normal_stiffness=p["bond_normal_stiffness"],
                    shear_stiffness=p["bond_shear_stiffness"],
                    normal_strength=p["bond_normal_strength"],
                    shear_strength=p["bond_shear_strength"], radius=rb,
                    damping=self.bond_damping)
        try:
            if bs.n_bonds:
                sim.add_bond(idx[bs.pairs[:, 0]], idx[bs.pairs[:, 1]], **bond)
        except DemInputError as exc:
            raise DemInputError(f"{self.name}: {exc}") from None
        top = float(P[:, 2].max() + r)
        sim.add_wall(Plane(point=(0.0, 0.0, 0.0), normal=(0.0, 0.0, 1.0)), mwall, name="plate")
        platen = sim.add_wall(Plane(point=(0.0, 0.0, top), normal=(0.0, 0.0, -1.0)), mwall,
                              name="platen")
        plate = sim.wall("plate")
        v = self.platen_speed
        platen.set_velocity((0.0, 0.0, -v), start=0.0)
        dt = sim.set_time_step(self.time_step_fraction, self.bond_step_fraction)
        dt_rayleigh = self.time_step_fraction * sim.rayleigh_time()
        final = self.final_displacement
        # the step is re-checked every check_travel of platen travel (stiffer contacts)
        check_travel = min(0.25 * self.curve_resolution, 0.0025 * final)
        stab = _StepGuard(sim, p, self.bond_step_fraction, self.bond_damping, dt_rayleigh, top,
                          2.0 * check_travel)
        disp, force, support, kin, broken = [], [], [], [], []
        steps = 0
        next_check = 0.0
        # half a curve interval beyond the end: the last curve point is centred on it
        t_end = (final + 0.5 * self.curve_resolution) / v
        while sim.time < t_end - 0.5 * sim.time_step:
            d_now = v * sim.time
            if d_now >= next_check - 1e-15:
                new_dt = stab.step(d_now)
                if new_dt < sim.time_step:
                    sim.set_time_step(seconds=new_dt)
                next_check = d_now + check_travel
            dt = sim.time_step
            # about 25 samples per curve interval, at most every 200 steps
            chunk = int(max(1, min(200, round(self.curve_resolution / v / dt / 25.0))))
            m = int(max(1, min(chunk, round((t_end - sim.time) / dt))))
            sim.run_steps(m)
            steps += m
            disp.append(-float(platen.displacement[2]))
            force.append(float(platen.force[2]))
            support.append(-float(plate.force[2]))
            kin.append(sim.kinetic_energy())
            broken.append(sim.n_bonds_total - sim.n_bonds)
        disp, force, support, kin, broken = (np.asarray(x, float) for x in
                                             (disp, force, support, kin, broken))
        done = steps
        stab_info = stab.summary()
        wall_s = _time.perf_counter() - t_start
        res = self._result(sim, bs, p, rb, fd, rho_e, dt, done, wall_s, disp, force, support,
                           kin, broken)
        res.info.update(stab_info)
        res.info["seed_scale"] = float(self.seed_scale(seed))
        return res

    # ------------------------------------------------------------------ evaluation
    def _result(self, sim, bs, p, rb, fd, rho_e, dt, steps, wall_s, disp, force, support, kin,
                broken) -> LabResult:
        # curve points at k res (k >= 1), each the mean of the samples within +/- res/2 (an
        # unbiased value at the point, to O(res^2)); the curve starts at (0, 0)
        res = self.curve_resolution
        nbin = int(math.floor(self.final_displacement / res + 1e-9))
        which = np.floor(disp / res + 0.5).astype(np.int64)
        keep = (which >= 1) & (which <= nbin)
        which = which[keep] - 1
        disp, force, support, kin, broken = (x[keep] for x in (disp, force, support, kin, broken))
        cnt = np.bincount(which, minlength=nbin)
        ok = cnt > 0

        def mean(x):
            return np.bincount(which, weights=x, minlength=nbin)[ok] / cnt[ok]

        xc = (np.arange(1, nbin + 1) * res)[ok]
        fmean = mean(force)
        smean = mean(support)
        kmean = mean(kin)
        bmax = np.maximum.accumulate(broken)
        bcur = np.array([bmax[which == q].max() for q in np.flatnonzero(ok)])
        curve = np.column_stack([np.concatenate([[0.0], xc]), np.concatenate([[0.0], fmean])])

        dc = self.crush_displacement
        f_crush = float(np.interp(dc, curve[:, 0], curve[:, 1]))
        ipk = int(np.argmax(fmean))
        # first major failure: the force falls failure_drop below its running peak
        run_max = np.maximum.accumulate(fmean)
        floor = 0.02 * max(float(fmean.max()), 1e-30)
        drop = np.flatnonzero((fmean < (1.0 - self.failure_drop) * run_max) & (run_max > floor))
        if drop.size:
            k = int(drop[0])
            kp = int(np.argmax(fmean[:k + 1]))
            f_fail, d_fail = float(fmean[kp]), float(xc[kp])
        else:
            f_fail, d_fail = math.nan, math.nan
        # quasi-static check: kinetic energy against the platen's work so far
        work = np.concatenate([[0.0], np.cumsum(0.5 * (curve[1:, 1] + curve[:-1, 1])
                                                * np.diff(curve[:, 0]))])[1:]
        late = xc >= 0.1 * self.final_displacement
        ratio = float(np.max(kmean[late] / np.maximum(work[late], 1e-300))) if late.any() else math.nan
        # secant stiffness up to 10 % of the crush displacement
        d10 = 0.1 * dc
        stiff = float(np.interp(d10, curve[:, 0], curve[:, 1]) / (1e3 * d10))
        b_crush = float(np.interp(dc, np.concatenate([[0.0], xc]), np.concatenate([[0.0], bcur])))
        nb = max(bs.n_bonds, 1)
        # where the bonds break fastest: the 0.1 mm window with the most breakages
        win = max(1, int(round(1e-4 / res)))
        inc = np.diff(np.concatenate([[0.0], bcur]))
        per_win = np.convolve(inc, np.ones(win), mode="valid") if inc.size >= win else inc.sum(keepdims=True)
        kw = int(np.argmax(per_win)) if per_win.size else 0
        brk_d = float(xc[min(kw + win - 1, xc.size - 1)]) if per_win.size and per_win[kw] > 0 else math.nan
        responses = {
            "crushing_force": f_crush,
            "peak_force": float(fmean[ipk]),
            "peak_displacement_mm": 1e3 * float(xc[ipk]),
            "failure_force": f_fail,
            "failure_displacement_mm": 1e3 * d_fail,
            "stiffness_n_per_mm": stiff,
            "bonds_broken_at_crush": b_crush,
            "bonds_broken_fraction": float(broken[-1]) / nb,
            "kinetic_energy_ratio": ratio,
        }
        curves = {
            "force_displacement": curve,
            "support_force": np.column_stack([xc, smean]),
            "bonds_broken": np.column_stack([xc, bcur]),
            "kinetic_energy": np.column_stack([xc, kmean]),
        }
        bd = sim.bonds
        ok = bd["intact"]
        if ok.any():
            A = math.pi * bd["radius"][ok] ** 2
            Jp = 0.5 * math.pi * bd["radius"][ok] ** 4
            sig = (bd["normal_force"][ok] / A
                   + 2 * np.linalg.norm(bd["bending_moment"][ok], axis=1) * bd["radius"][ok] / Jp)
            tau = (np.linalg.norm(bd["shear_force"][ok], axis=1) / A
                   + np.abs(bd["twisting_moment"][ok]) * bd["radius"][ok] / Jp)
            stress_ratio = float(max((sig / bd["normal_strength"][ok]).max(),
                                     (tau / bd["shear_strength"][ok]).max()))
        else:
            stress_ratio = math.nan
        info = {
            "simulated_time": float(sim.time), "steps": float(steps), "time_step_final": float(dt),
            "wall_seconds": float(wall_s),
            "element_steps_per_second": float(steps * bs.n_elements / max(sim.stats.wall_seconds, 1e-12)),
            "rayleigh_time": float(sim.rayleigh_time()),
            "bond_critical_time_step": float(sim.bond_critical_time_step()),
            "n_elements": float(bs.n_elements), "n_bonds": float(bs.n_bonds),
            "bonds_per_element": float(bs.bonds_per_element),
            "bonds_broken_tension": float((bd["state"] == 1).sum()),
            "bonds_broken_shear": float((bd["state"] == 2).sum()),
            "element_density": float(rho_e), "density_scaling": float(self.density_scaling),
            "compensation_factor": float(rho_e / self.seed_real_density),
            "model_mass": float(rho_e * bs.element_volume),
            "model_height": float(bs.extents[ORIENTATIONS[self.orientation]]),
            "bond_radius": float(rb), "bond_formation_distance": float(fd),
            "platen_speed": float(self.platen_speed),
            "quasi_static": float(ratio < 0.01) if math.isfinite(ratio) else math.nan,
            "support_to_platen": float(np.interp(dc, xc, smean) / f_crush) if f_crush else math.nan,
            "platen_work": float(work[-1]) if work.size else 0.0,
            "major_failure_found": float(bool(drop.size)),
            "max_bond_stress_ratio": stress_ratio,
            "breakage_peak_displacement_mm": 1e3 * brk_d,
            "breakage_peak_bonds_per_0_1mm": float(per_win[kw]) if per_win.size else 0.0,
            "speed_over_lab": float(self.platen_speed / (1e-3 / 60.0)),
        }
        snapshot = {"positions": sim.positions, "radii": sim.radii, "velocities": sim.velocities}
        return LabResult(responses=responses, snapshot=snapshot, curves=curves, info=info)


class _StepGuard:
    """Keeps the step below the critical step of the bonds and of the Hertz-Mindlin contacts
    at the overlaps reached.  The Rayleigh time assumes small overlaps; compressed by 40 %,
    the contacts of a close packing become stiffer than the bonds, and a step of 20 % of
    the Rayleigh time is then unstable (measured: the kinetic energy grows by orders of
    magnitude and bonds break from the noise).  At each check the contacts present, every
    overlap grown by `margin` (the platen travel to the next check), join the intact bonds
    in :func:`dem.bonded.critical_time_step`, with the largest damping ratio of the
    dashpots (Hertz: sqrt(5/6) |beta|, bonds: their zeta); the step becomes bond_fraction
    of that critical step when this is below the Rayleigh-based step."""

    def __init__(self, sim, p, bond_fraction, bond_damping, dt_rayleigh, top, margin):
        from dem.materials import damping_ratio, pair_table
        self.sim = sim
        self.fraction = bond_fraction
        self.dt_rayleigh = dt_rayleigh
        self.top = top
        self.margin = margin
        table = pair_table(sim.materials, sim.interactions)
        self.e_eff = table[:, :, 0]
        self.g_eff = table[:, :, 1]
        self.ew = (table[0, 1, 0], table[0, 1, 1])        # seed (0) - steel (1)
        self.mu_r = float(p["rolling_friction_seed_seed"])
        beta = max(abs(damping_ratio(p[k])) for k in ("restitution_seed_seed",
                                                         "restitution_seed_wall"))
        self.zeta = max(math.sqrt(5.0 / 6.0) * beta, float(bond_damping))
        self.checks = 0
        self.smallest = math.inf
        self.max_overlap = 0.0

    def step(self, d_now: float) -> float:
        """The step to use from platen displacement d_now (m) on, s."""
        from dem.bonded import critical_time_step, hertz_mindlin_springs
        sim = self.sim
        pos, rad = sim._pos, sim._rad
        # wall contacts: the plate z = 0 and the platen z = top - d_now
        walls = []
        for ov in (rad - pos[:, 2], pos[:, 2] + rad - (self.top - d_now)):
            for i in np.flatnonzero(ov > -self.margin):
                walls.append((i, ov[i], self.ew[0], self.ew[1]))
        I, J, kn, kt, rs, delta = hertz_mindlin_springs(pos, rad, sim._mat, self.e_eff,
                                                        self.g_eff, walls, margin=self.margin)
        if delta.size:
            self.max_overlap = max(self.max_overlap, float(delta.max()) - self.margin)
        kw = np.zeros(I.size)
        kb = 2.25 * kn * self.mu_r ** 2 * rs ** 2          # the epsd rolling spring
        bonds = sim.bonds
        ok = bonds["intact"]
        if ok.any():
            sn, st, rb = (bonds[k][ok] for k in ("normal_stiffness", "shear_stiffness", "radius"))
            A = math.pi * rb ** 2
            Jp = 0.5 * math.pi * rb ** 4
            I = np.concatenate([I, bonds["i"][ok]])
            J = np.concatenate([J, bonds["j"][ok]])
            kn = np.concatenate([kn, sn * A])
            kt = np.concatenate([kt, st * A])
            kw = np.concatenate([kw, st * Jp])
            kb = np.concatenate([kb, 0.5 * sn * Jp])
        tc = critical_time_step(sim._mass, sim._inertia, pos, rad, I, J, kn, kt, kw, kb,
                                damping=self.zeta)
        self.checks += 1
        self.smallest = min(self.smallest, tc)
        return min(self.dt_rayleigh, self.fraction * tc)

    def summary(self) -> dict:
        return {"step_checks": float(self.checks), "critical_step_smallest": float(self.smallest),
                "max_overlap": float(self.max_overlap)}
