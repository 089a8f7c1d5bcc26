"""Free-drop restitution test: one seed dropped onto a plate, e = sqrt(h / H).

The lab version (SPEC, Study A): a seed is released from H = 150 mm above a steel plate and
the height h its lowest point reaches after the first bounce is read off a high-speed video;
the coefficient of restitution is e = sqrt(h / H).

The virtual version drops one sphere of the seed's equivalent volume (the volume of the
seed's axes L, W, T by :func:`dem.shapes.seed_volume`, radius r = (3 V / 4 pi)^(1/3)) onto an
infinite plate (:class:`dem.Plane`) made of the wall material, with Hertz-Mindlin contact,
and measures h the same way: the largest height of the sphere's bottom after the first
bounce.  Responses: ``restitution`` = sqrt(h / H) (-) and ``rebound_height_mm`` = h (mm).

A hand release is never perfect: each run draws, from its seed, a lateral velocity
(normal, sd ``lateral_speed_sd`` m/s per horizontal axis), a spin (normal, sd ``spin_sd``
rad/s per axis) and a release-height error (normal, sd ``release_height_sd`` m; e is still
computed with the nominal H, as in the lab).  The first two do not change the normal rebound
of a sphere (the normal and tangential laws are independent); the third gives replicate runs
the spread a t-test needs (0.33 % of e per mm at H = 150 mm).  Where the contact falls on
the step grid adds +/- 0.15 % at the default step (0.01 % at a ten times finer one).

Cost: only the contact is integrated at a fine step (``time_step_fraction`` of the Rayleigh
time, default 0.02: about 100 steps per contact at Study A's values).  The free flight before
and after it is integrated with steps near the Rayleigh time: velocity Verlet is exact for a
constant force, so this changes nothing but the cost, and the rise is cut into steps that end
exactly at the apex (the run stops there).  About 3,000 steps per run, a few hundredths of a
second after compilation.

A run whose rebound rises above the release height has gained energy: the integration
diverged (a time step too large for the contact stiffness).  It raises FloatingPointError,
as the engine does for a non-finite position; so does a contact resolved by fewer than
``MIN_CONTACT_STEPS`` (10) steps, whose rebound would be numerically meaningless (at 5
steps e comes out 11 % low, at 2 it can exceed the input).
"""
from __future__ import annotations

import math
import time as _time

import numpy as np

from dem.errors import DemInputError
from dem.labtests.base import LabResult
from dem.labtests.settings import (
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
from dem.shapes import seed_volume
from dem.simulation import Simulation
from dem.walls import Plane

__all__ = ["DropTest", "DEFAULTS", "SETTINGS", "PRESETS"]

# fewer steps than this across the contact give a rebound that means nothing (numerically
# broken, like a divergence): the run fails instead of reporting it
MIN_CONTACT_STEPS = 10

PARAMETERS = ("restitution_seed_wall", "friction_seed_wall", "rolling_friction_seed_wall",
              "seed_shear_modulus", "seed_poisson", "seed_density")

SETTINGS: dict[str, Setting] = {
    **seed_settings(STUDY_A, population=False),
    "drop_height": Setting(STUDY_A.value("drop_height"), "m", "H, height of the sphere's "
                           f"bottom above the plate at release ({STUDY_A.note('drop_height')})"),
    **wall_settings(STEEL),
    "lateral_speed_sd": Setting(0.02, "m/s", "sd of the release's lateral velocity, per "
                                "horizontal axis", lo=0.0, lo_open=False),
    "spin_sd": Setting(5.0, "rad/s", "sd of the release's spin, per axis", lo=0.0, lo_open=False),
    "release_height_sd": Setting(1.0e-3, "m", "sd of the release height (at most 10 % of "
                                 "drop_height; e is computed with the nominal H)", lo=0.0,
                                 lo_open=False),
    **common("time_step_fraction", time_step_fraction=0.02),
    **rolling_settings(STUDY_A),
    **common("threads"),
    # The seed is one solid sphere of the formula volume: the measured density, 954 kg/m^3,
    # gives it the mass of the seed its volume stands for (1063 is the density of Study A's
    # 440-sphere fill; see dem/labtests/sources.py).  The restitution does not depend on it.
    **contact_settings(STUDY_A, PARAMETERS, seed_density="density of the seed (mass = "
                       "density x the sphere's volume)"),
}
SETTINGS["time_step_fraction"] = SETTINGS["time_step_fraction"].but(
    meaning="fidelity: time step during the contact as a fraction of the Rayleigh time (the "
    "free flight takes steps near the Rayleigh time: exact for a constant force)")
SETTINGS["threads"] = SETTINGS["threads"].but(
    meaning="Numba threads of the simulation (1: one sphere has nothing to share out; None: "
    "Numba's setting)")

# the values a run takes for parameters left out
DEFAULTS = {k: SETTINGS[k].default for k in PARAMETERS}

# the drop has nothing to reduce (a run takes a few hundredths of a second): its reduced
# fidelity is the full one, so that `fidelity: reduced` means "the cheap version" in every study
PRESETS: dict[str, dict] = {"full": {}, "reduced": {}}


class DropTest(SettingsMixin):
    """Virtual free-drop restitution test of one seed on a plate.

    ``DropTest(fidelity="full", **settings)``: every entry of :data:`SETTINGS` (SI units),
    among them:

    seed_length, seed_width, seed_thickness: the seed's axes (m), Study A's by default; the
        sphere dropped has the volume of these axes (SPEC's seed-volume formula).
    drop_height: H, height of the sphere's bottom above the plate at release (m), > 0.
    wall_density (kg/m^3), wall_shear_modulus (Pa), wall_poisson (-): the plate (steel).
    lateral_speed_sd (m/s), spin_sd (rad/s), release_height_sd (m): the seeded release
        perturbation (see the module docstring), each >= 0.
    time_step_fraction: step during the contact, as a fraction of the Rayleigh time, in
        (0, 1].
    rolling_model: rolling-friction law of the contact ("constant_torque" = SPEC's type A).
    threads: Numba threads of the simulation (default 1: one sphere has nothing to share out;
        None: Numba's setting).

    The contact parameters (:attr:`parameters`) are settings too: their defaults are the
    values a run takes for those its ``params`` leave out.
    """

    name = "drop"
    parameters = PARAMETERS
    responses = ("restitution", "rebound_height_mm")
    response_units = {"restitution": "-", "rebound_height_mm": "mm"}
    SETTINGS = SETTINGS
    PRESETS = PRESETS

    def __init__(self, fidelity: str | dict = "full", **settings):
        s = self._resolve(fidelity, settings)
        check_axes(self.name, s)
        for k, v in s.items():
            if k not in self.parameters:
                setattr(self, k, v)
        try:
            volume = seed_volume(s["seed_length"], s["seed_width"], s["seed_thickness"])
        except ValueError as exc:
            raise DemInputError(f"{self.name}: {exc}") from None
        self.radius = (3.0 * volume / (4.0 * math.pi)) ** (1.0 / 3.0)
        if s["release_height_sd"] > 0.1 * s["drop_height"]:
            raise DemInputError(f"{self.name}: release_height_sd = {s['release_height_sd']!r} m "
                                f"must be at most 10 % of the drop height "
                                f"({0.1 * s['drop_height']:g} m)")

    def __repr__(self):
        return (f"DropTest(H = {self.drop_height:g} m, sphere radius {self.radius:.4g} m, "
                f"time_step_fraction {self.time_step_fraction:g})")

    # ------------------------------------------------------------------
    def _simulation(self, p: dict[str, float]) -> Simulation:
        sim = Simulation(gravity=(0.0, 0.0, -9.81), threads=self.threads)
        seed = sim.add_material("seed", density=p["seed_density"],
                                shear_modulus=p["seed_shear_modulus"], poisson=p["seed_poisson"])
        wall = sim.add_material("wall", density=self.wall_density,
                                shear_modulus=self.wall_shear_modulus, poisson=self.wall_poisson)
        kw = dict(restitution=p["restitution_seed_wall"], friction=p["friction_seed_wall"],
                  rolling_friction=p["rolling_friction_seed_wall"], rolling_model=self.rolling_model,
                  rolling_lever=self.rolling_lever)
        # one sphere never touches another, but every pair of materials present needs a law
        sim.set_interaction(seed, seed, **kw)
        sim.set_interaction(seed, wall, **kw)
        sim.add_wall(Plane(point=(0.0, 0.0, 0.0), normal=(0.0, 0.0, 1.0)), wall, name="plate")
        return sim

    def run(self, params: dict | None = None, seed: int = 0) -> LabResult:
        """Drop the sphere once; ``params`` (SI) override the settings' values (by default
        :data:`DEFAULTS`); ``seed`` draws the
        release perturbation.  Returns responses ``restitution`` (-) and
        ``rebound_height_mm`` (mm), the final state as ``snapshot`` and run facts in ``info``
        (impact and rebound speeds m/s, contact duration s and largest overlap m, both
        sampled every 1/40 of the Hertz contact duration, steps, s)."""
        t_start = _time.perf_counter()
        p, _ = self._run_settings(params)
        rng = np.random.default_rng(seed)
        g = 9.81
        r = self.radius
        H = self.drop_height
        h0 = H + self.release_height_sd * rng.standard_normal()
        v_lat = self.lateral_speed_sd * rng.standard_normal(2)
        spin = self.spin_sd * rng.standard_normal(3)

        sim = self._simulation(p)
        sim.add_spheres("seed", positions=[[0.0, 0.0, r + h0]], radii=r,
                        velocities=[[v_lat[0], v_lat[1], 0.0]], angular_velocities=[spin])
        t_r = sim.rayleigh_time()
        dt_fine = sim.set_time_step(self.time_step_fraction)
        dt_flight = 0.9 * t_r
        v_impact = math.sqrt(2.0 * g * h0)
        steps = 0

        # 1. free fall at the flight step, stopped a few flight steps above the plate
        clearance = 4.0 * v_impact * dt_flight
        if h0 > clearance:
            n = int(math.sqrt(2.0 * (h0 - clearance) / g) / dt_flight)
            sim.set_time_step(seconds=dt_flight)
            sim.run_steps(n)
            steps += n
        sim.set_time_step(seconds=dt_fine)

        # 2. approach and contact at the fine step, in chunks of about 1/40 of the Hertz
        #    contact duration (Johnson 1985: t_c = 2.94 delta_max / v), until lift-off; the
        #    steps after lift-off within a chunk are free flight again
        m = p["seed_density"] * 4.0 / 3.0 * math.pi * r ** 3
        e_seed = 2.0 * p["seed_shear_modulus"] * (1.0 + p["seed_poisson"])
        e_wall = 2.0 * self.wall_shear_modulus * (1.0 + self.wall_poisson)
        e_eff = 1.0 / ((1.0 - p["seed_poisson"] ** 2) / e_seed + (1.0 - self.wall_poisson ** 2) / e_wall)
        d_max = (15.0 * m * v_impact ** 2 / (16.0 * e_eff * math.sqrt(r))) ** 0.4
        t_hertz = 2.9432 * d_max / v_impact
        chunk = max(1, int(t_hertz / dt_fine / 40.0))
        t_contact = 0.0
        max_overlap = 0.0
        touched = False
        max_fine = int((2.0 * clearance / v_impact + 20.0 * t_hertz) / dt_fine) + 100
        done_fine = 0
        while True:
            sim.run_steps(chunk)
            steps += chunk
            done_fine += chunk
            z = sim.positions[0, 2]
            overlap = r - z
            if overlap > 0.0:
                touched = True
                t_contact += chunk * dt_fine
                max_overlap = max(max_overlap, overlap)
            elif touched and sim.velocities[0, 2] > 0.0:
                break
            if done_fine > max_fine:
                raise FloatingPointError(
                    f"drop test: no lift-off within {done_fine} contact steps (t = {sim.time:.4g} s, "
                    f"{done_fine * dt_fine / t_hertz:.0f} Hertz contact durations); the contact "
                    f"did not end")
        v_rebound = float(sim.velocities[0, 2])

        # 3. the rise, in whole steps that end at the apex (velocity Verlet is exact here)
        t_apex = v_rebound / g
        n = max(1, int(math.ceil(t_apex / dt_flight)))
        sim.set_time_step(seconds=t_apex / n)
        sim.run_steps(n)
        steps += n
        h = float(sim.positions[0, 2]) - r
        if h > h0:
            raise FloatingPointError(
                f"drop test diverged: the rebound ({1e3 * h:.4g} mm) rises above the release "
                f"height ({1e3 * h0:.4g} mm), the contact created energy (time step "
                f"{dt_fine:.3g} s too large for the contact stiffness)")
        contact_steps = int(round(t_contact / dt_fine))
        if contact_steps < MIN_CONTACT_STEPS:
            raise FloatingPointError(
                f"drop test: the contact was resolved by {contact_steps} time step(s) only (at "
                f"least {MIN_CONTACT_STEPS} are needed for a meaningful rebound); lower "
                f"time_step_fraction (now {self.time_step_fraction:g})")
        h = max(h, 0.0)
        snapshot = {"positions": sim.positions, "radii": sim.radii,
                    "velocities": sim.velocities, "angular_velocities": sim.angular_velocities}
        info = {"simulated_time": float(sim.time), "steps": float(steps),
                "wall_seconds": _time.perf_counter() - t_start,
                "release_height": float(h0), "impact_speed": v_impact,
                "rebound_speed": v_rebound, "contact_duration": t_contact,
                "max_overlap": max_overlap, "radius": r, "time_step_contact": dt_fine}
        return LabResult(responses={"restitution": math.sqrt(h / H), "rebound_height_mm": 1e3 * h},
                         snapshot=snapshot, info=info)
