"""Cylinder-lift stacking angle (Study A of docs/sources.md).

The lab: a steel cylinder (inner diameter 50 mm, height 150 mm) stands on a steel plate;
100 g of seed is poured in; the cylinder is lifted at 0.05 m/s; the seeds run out at its foot
and form a conical pile; the pile is photographed from the side and a straight line is
fitted to each flank; the stacking angle is the mean of the two flank angles.

The virtual test, step by step (SI units inside; settings in metres, kilograms, seconds):

1. Seeds: the seed count is the smallest whose total mass reaches ``seed_mass x mass_scale``
   (each seed's mass is density x its volume, volumes drawn from the measured normal
   distribution; see :mod:`dem.labtests.seeds` for the volume of a model seed).  They are
   placed without overlap, randomly oriented, in a loose column
   inside the cylinder (solid fraction ``pour_solid_fraction``); the cylinder wall reaches
   up to the column's top during the pour, which stands for the pouring hand.
2. Fill: the seeds fall and settle until the kinetic energy stays below that of every seed
   moving at ``settle_speed`` at two checks in a row (``fill_time_cap`` at most).  A fill
   higher than ``cylinder_height`` is an error: that mass does not fit.
3. Lift: the cylinder rises at ``lift_speed`` until its lower edge is above every seed that
   is inside it or touching it (checked every ``check_interval``); then it is removed.  No
   simulated time is spent lifting an empty cylinder.
4. Pile: the seeds settle by the same criterion (``pile_time_cap`` at most).
5. Measurement: :func:`dem.measure_pile_angle` on every member sphere, side views at
   ``azimuths`` about the cylinder axis, pixel ``pixel_size``, flank windows without the
   ``apex_exclude`` and ``toe_exclude`` fractions; the angle is the mean over views and sd
   their standard deviation.

Responses: ``stacking_angle`` (deg), ``stacking_angle_sd`` (deg, over views).
"""
from __future__ import annotations

import math
import time

import numpy as np

import dem
from dem.errors import DemInputError
from dem.labtests.base import LabResult
from dem.labtests.measure import angle_figure_png, measure_pile_angle
from dem.labtests.seeds import (
    SeedModel,
    add_seeds,
    body_index,
    draw_orientations,
    draw_scales,
    pour_column,
    seed_masses,
    sub_seeds,
)
from dem.labtests.settings import (
    CONTACT_PARAMETERS,
    Setting,
    SettingsMixin,
    add_seed_and_wall,
    common,
    contact_settings,
    rolling_settings,
    seed_settings,
    sort_while_running,
    wall_settings,
)
from dem.labtests.sources import STEEL, STUDY_A

# Study A's device, seed and contacts.  The seed's density is the measured 954 kg/m^3: the
# rigid model seed has the ellipsoid's volume, the seed's own, so no density compensation
# (see dem/labtests/sources.py).
SETTINGS: dict[str, Setting] = {
    "cylinder_diameter": Setting(STUDY_A.value("cylinder_diameter"), "m", "inner diameter of "
                                 f"the cylinder ({STUDY_A.note('cylinder_diameter')})"),
    "cylinder_height": Setting(STUDY_A.value("cylinder_height"), "m", "height of the cylinder "
                               "(the settled fill must fit)"),
    "seed_mass": Setting(STUDY_A.value("seed_mass"), "kg", "mass of seed poured into the "
                         f"cylinder ({STUDY_A.note('seed_mass')})"),
    "lift_speed": Setting(STUDY_A.value("lift_speed"), "m/s", "speed at which the cylinder is "
                          f"lifted ({STUDY_A.note('lift_speed')})"),
    **seed_settings(STUDY_A),
    # 10 spheres: the smallest count whose stacking angle moves by no more than its
    # run-to-run spread on going to 20; 5 stand 6 deg higher (docs/validation/seed-models.md,
    # "Spheres per seed")
    **common("n_spheres", n_spheres=10),
    **wall_settings(STEEL),
    # Study A's DEM seed is 440 bonded elements of 0.35 mm, each turning on its neighbours
    # with its own radius as the lever; a rigid clump's centre-of-mass distance is 5-13 times
    # that (docs/validation/seed-models.md, "The rolling-friction lever")
    **rolling_settings(STUDY_A, model="constant_torque_fixed"),
    **common("mass_scale", "shear_modulus_scale", "time_step_fraction", "settle_speed",
             "check_interval"),
    "fill_time_cap": Setting(1.5, "s", "longest simulated time for the fill to settle"),
    "pile_time_cap": Setting(2.0, "s", "longest simulated time for the pile to settle"),
    **common("pour_solid_fraction", "pixel_size", "azimuths", "apex_exclude", "toe_exclude",
             "skin_factor", "skin_steps", "sort_interval", "threads"),
    **contact_settings(STUDY_A),
}

# the reduced preset: fewer spheres per seed, half the mass, a ten times softer seed (time
# step x 3.2): seconds a run where full scale takes minutes (docs/performance.md); the
# quickstart takes it with the 5-sphere seed, 2 deg below the full device (quickstart-device.md)
PRESETS: dict[str, dict] = {
    "full": {},
    "reduced": {"n_spheres": 3, "mass_scale": 0.5, "shear_modulus_scale": 0.1,
                "time_step_fraction": 0.25, "pixel_size": 3.0e-4},
}


class CylinderLift(SettingsMixin):
    """Cylinder-lift stacking-angle test (Study A); see the module docstring.

    ``CylinderLift(fidelity="full", **settings)``: every entry of :data:`SETTINGS` may be
    given (SI units); ``fidelity="reduced"`` starts from :data:`PRESETS["reduced"]`.  Bad
    values raise :class:`dem.DemInputError` naming the setting and its allowed range.
    ``run(params, seed)`` takes the contact/material parameters in :attr:`parameters` (SI;
    names left out keep the settings' values) and returns a :class:`LabResult`.
    """

    name = "cylinder_lift"
    parameters = CONTACT_PARAMETERS
    SETTINGS = SETTINGS
    PRESETS = PRESETS
    responses = ("stacking_angle", "stacking_angle_sd")
    response_units = {"stacking_angle": "deg", "stacking_angle_sd": "deg"}

    def __init__(self, fidelity: str | dict = "full", **settings):
        s = self._resolve(fidelity, settings)
        self.seed_model = SeedModel(s["seed_length"], s["seed_width"], s["seed_thickness"],
                                    s["seed_volume_mean"], s["seed_volume_sd"], s["n_spheres"],
                                    s["volume_truncate"], s["keep_seed_mass"]).validate(self.name)
        big = self.seed_model.largest_length
        if not s["cylinder_diameter"] > big:
            raise DemInputError(
                f"{self.name}: cylinder_diameter = {s['cylinder_diameter']!r} m is not larger than "
                f"the largest seed (length {big:.4g} m at +{s['volume_truncate']:g} sd); allowed "
                f"range ({big:.4g}, inf) m")
        if not s["cylinder_height"] > big:
            raise DemInputError(
                f"{self.name}: cylinder_height = {s['cylinder_height']!r} m is not larger than the "
                f"largest seed ({big:.4g} m); allowed range ({big:.4g}, inf) m")
        self._check_mass_fits(s["seed_density"])

    # no loose random fill of seeds is denser than random close packing of spheres
    MAX_SOLID_FRACTION = 0.64

    def _check_mass_fits(self, density):
        s = self.settings
        area = math.pi * (0.5 * s["cylinder_diameter"]) ** 2
        t = self.seed_model.template(self.name)
        # mass per unit solid volume of the model seeds
        rho_model = density * (t.seed_volume / t.volume if s["keep_seed_mass"] else 1.0)
        m_max = self.MAX_SOLID_FRACTION * area * s["cylinder_height"] * rho_model
        m = s["seed_mass"] * s["mass_scale"]
        if m > m_max:
            raise DemInputError(
                f"{self.name}: seed_mass = {s['seed_mass']!r} kg (x mass_scale {s['mass_scale']:g}) "
                f"does not fit in the cylinder (diameter {s['cylinder_diameter']:g} m, height "
                f"{s['cylinder_height']:g} m) even at a solid fraction of {self.MAX_SOLID_FRACTION}; "
                f"allowed range (0, {m_max:.4g}] kg at seed density {density:g} kg/m^3")

    def __repr__(self):
        return f"CylinderLift(fidelity={self.fidelity!r})"

    # ------------------------------------------------------------------ run
    def run(self, params: dict | None = None, seed: int = 0) -> LabResult:
        """One virtual test: contact parameters in (SI), stacking angle out (deg)."""
        t_wall = time.perf_counter()
        s, given = self._run_settings(params)
        if "seed_density" in given:
            self._check_mass_fits(s["seed_density"])
        seeds = sub_seeds(seed, 3)
        model = self.seed_model
        template = model.template(self.name)

        sim = dem.Simulation(gravity=(0.0, 0.0, -9.81), threads=s["threads"])
        seed_mat, steel = add_seed_and_wall(sim, s, "steel")

        # 1. seeds: the smallest count whose mass reaches the target
        target = s["seed_mass"] * s["mass_scale"]
        m_mean = s["seed_density"] * template.seed_volume
        n_draw = int(math.ceil(1.25 * target / m_mean)) + 20
        scales = draw_scales(model, n_draw, seeds[0])
        cum = np.cumsum(seed_masses(template, scales, s["seed_density"], model.keep_seed_mass))
        n = int(np.searchsorted(cum, target)) + 1
        if n > n_draw:       # cannot happen with the 25 % margin unless the sd is huge
            raise DemInputError(f"{self.name}: seed_mass {target:g} kg needs more seeds than drawn")
        scales = scales[:n]
        quats = draw_orientations(n, seeds[1])
        R = 0.5 * s["cylinder_diameter"]
        centres, z_top = pour_column(template, scales, quats, "cylinder", (0.0, 0.0, R), 0.0,
                                     seeds[2], s["pour_solid_fraction"], self.name)
        n_elem = add_seeds(sim, seed_mat, template, centres, quats, scales, model.keep_seed_mass)
        sim.add_wall(dem.Plane(point=(0, 0, 0), normal=(0, 0, 1)), steel, name="plate")
        tube = sim.add_wall(dem.Cylinder(radius=R, height=max(s["cylinder_height"], z_top + 0.01),
                                         base=(0.0, 0.0, 0.0)), steel, name="cylinder")
        sim.skin = s["skin_factor"] * float(np.min(sim.radii))
        sim.skin_steps = s["skin_steps"]
        dt = sim.set_time_step(s["time_step_fraction"])
        sort_while_running(sim, s["sort_interval"])
        settle = dict(rms_speed=s["settle_speed"], check_every=s["check_interval"])

        # 2. fill
        t0 = sim.time
        fill_settled = sim.run_until_settled(max_time=s["fill_time_cap"], **settle)
        t_fill = sim.time - t0
        P, Rr = sim.positions, sim.radii
        fill_height = float(np.max(P[:, 2] + Rr))
        if fill_height > s["cylinder_height"]:
            raise DemInputError(
                f"{self.name}: seed_mass = {s['seed_mass']!r} kg (x mass_scale {s['mass_scale']:g}) "
                f"does not fit: the settled fill is {fill_height:.4g} m high, above "
                f"cylinder_height = {s['cylinder_height']:g} m; allowed seed_mass about "
                f"<= {s['seed_mass'] * s['cylinder_height'] / fill_height:.3g} kg")

        # 3. lift until the lower edge clears every seed inside or touching the cylinder
        t_lift0 = sim.time
        tube.set_velocity((0.0, 0.0, s["lift_speed"]), start=sim.time)
        lift_cap = s["cylinder_height"] + 0.01
        cleared = False
        while True:
            sim.run(s["check_interval"])
            P, Rr = sim.positions, sim.radii
            near = np.hypot(P[:, 0], P[:, 1]) <= R + Rr
            top = float(np.max(P[near, 2] + Rr[near])) if near.any() else 0.0
            lifted = float(tube.displacement[2])
            if lifted > top:
                cleared = True
                break
            if lifted > lift_cap:
                break
        tube.remove_at(sim.time)
        t_lift = sim.time - t_lift0
        lift_distance = lifted

        # 4. pile
        t0 = sim.time
        pile_settled = sim.run_until_settled(max_time=s["pile_time_cap"], **settle)
        t_pile = sim.time - t0

        # 5. measurement on every member sphere
        P, Rr = sim.positions, sim.radii
        try:
            res = measure_pile_angle(P, Rr, pixel_size=s["pixel_size"], azimuths=s["azimuths"],
                                     axis_center=(0.0, 0.0), apex_exclude=s["apex_exclude"],
                                     toe_exclude=s["toe_exclude"], floor_z=0.0, kind="cone")
        except ValueError as exc:
            raise RuntimeError(f"{self.name}: the pile could not be measured ({exc}); pile "
                               f"settled: {pile_settled}") from None
        png = angle_figure_png(res)
        steps = sim.stats.steps
        info = {
            "sim_time": sim.time, "steps": float(steps), "time_step": dt,
            "wall_seconds": time.perf_counter() - t_wall,
            "engine_seconds": sim.stats.wall_seconds, "list_rebuilds": float(sim.stats.rebuilds),
            "sphere_steps_per_second": (sim.stats.sphere_steps
                                        / max(sim.stats.wall_seconds, 1e-12)),
            "n_seeds": float(n), "n_spheres_total": float(n_elem),
            "spheres_per_seed": float(n_elem / n), "seed_mass": float(cum[n - 1]),
            "fill_time": t_fill, "fill_settled": float(fill_settled), "fill_height": fill_height,
            "pour_column_top": z_top, "lift_time": t_lift, "lift_distance": lift_distance,
            "lift_cleared": float(cleared), "pile_time": t_pile, "pile_settled": float(pile_settled),
            "pile_height": float(np.mean([v.height for v in res.views])),
            "seed": float(seed),
        }
        snapshot = {"positions": P, "radii": Rr, "velocities": sim.velocities,
                    "body": body_index(sim, n, n_elem)}
        return LabResult(
            responses={"stacking_angle": float(res.angle), "stacking_angle_sd": float(res.sd)},
            snapshot=snapshot, images={"stacking_angle": png}, info=info)

