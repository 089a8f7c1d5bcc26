"""Seed box with funnel and disk: repose and accumulation angles (Study B of docs/sources.md).

The lab: a plexiglass box 150 x 50 x 200 mm (length x width x height) is filled with seed;
a baffle is pulled out to open the box's outlet; the seeds run out, through a funnel under
the outlet, onto a disk of inner diameter 62 mm with a 20 mm rim.  Two angles from one run,
both measured on side photos by a straight-line fit: the repose angle of the slope left in
the box and the accumulation angle of the pile on the disk.

Device geometry (x along the box length, y across, z up; the box floor at z = 0, the box
from x = 0 to ``box_length``, y from -``box_width``/2 to +``box_width``/2).  The source does not
give the outlet, the funnel or the drop height; these are our choices, all settings:

* outlet: the bottom ``outlet_height`` (60 mm) of the end wall at x = ``box_length``, over the
  box's full width; the baffle is that part of the end wall and is removed at once (pulled
  out) when the fill has settled.  60 mm is about half the settled fill: the end wall above
  it holds the top of the fill like the device's end wall, and the box empties in about a
  second (a 40 mm outlet took twice as long, for the same slope).
* funnel: a cone frustum with a vertical axis at x = ``box_length + funnel_offset`` (30 mm
  beyond the end wall), y = 0; top diameter ``funnel_top_diameter`` (120 mm) at
  ``funnel_gap`` (10 mm) below the box floor, so that its top circle covers the outlet's
  footprint and the throw of the stream; exit diameter ``funnel_bottom_diameter`` (32 mm,
  3.5 seed lengths: wide enough not to arch or to hold the box's outflow back, narrow enough
  that the stream lands on the middle of the disk and builds a cone, where a 40 mm exit
  built a flat-topped heap); height ``funnel_height`` (70 mm): the wall stands 57 deg from
  the horizontal, steeper than the friction angle of seed on plexiglass up to friction 0.7
  (35 deg), so seeds slide off it.
* disk: ``disk_diameter`` (62 mm) with a rim ``rim_height`` (20 mm), centred under the
  funnel, its surface ``drop_height`` (60 mm) below the funnel exit: above the apex of a
  pile of up to about 45 deg on the rim, so the stream stays free.
* a sink ``sink_depth`` (30 mm) below the disk surface: the seeds that run over the rim
  leave the simulation when their centre passes it (:meth:`dem.Simulation.remove_below`,
  checked every ``check_interval``), as the lab's seeds fall to the floor and out of both
  photos.  A catch floor in its place would keep them all in the simulation, still moving
  and still costing their contacts (over a quarter of the seeds at full scale).

Filling: ``n_seeds`` seeds (default 5,272 as the source simulates), or, when ``fill_height``
is given, the count that fills the box to that height at solid fraction
``fill_solid_fraction``.  The source says the box is filled "to 3/4" (150 mm) and simulates
5,272 seeds; these do not fill 3/4 of it.  With the model seed's volume (the ellipsoid of
the axes, 88 mm^3, which the 1000-seed mass over the density confirms: 90 mm^3) 5,272 seeds
hold 4.6e-4 m^3 and settle to 122 mm (solid fraction 0.517, measured), 3/5 of the box; with
the formula volume (59 mm^3) they would fill only about 80 mm.  The default keeps the count
(``info["fill_height"]`` of a run says what it gave); ``fill_height=0.15``
asks for the 3/4 fill instead (about 6,500 seeds).

The run, step by step: seeds placed without overlap in a loose column inside the box
(walls extended up to its top during the pour), settled by the kinetic-energy criterion
(``fill_time_cap`` at most); the baffle removed; the run ends when the flow has stopped (the
same criterion at two checks in a row, at least ``min_flow_time`` after the pull, over the
seeds still in the test: those falling past the disk to the sink are out of it) or at
``flow_time_cap``.  Measurement on every member sphere (with ``rest_speed`` > 0: on those
slower than it, during the flow and at the end; off by default, because leaving out the seeds
still moving at the end does not narrow the spread between runs, docs/labtests.md):

* repose angle: the spheres inside the box, viewed along y (s = x), the free surface fitted
  from its crest (where the flat top left of the slope ends) to its toe as
  :func:`dem.measure_pile_angle` ``kind="slope"`` does; the sd is the fit's standard error.
* accumulation angle: the spheres above the disk's rim top and below the funnel exit within
  the rim's reach, side views at ``azimuths`` about the disk axis, the rim top as the floor
  (the pile the photo shows above the rim); mean and sd over views.

Responses: ``repose_angle``, ``repose_angle_se``, ``accumulation_angle``,
``accumulation_angle_sd`` (deg).

A run that ends with more than ``funnel_hold_limit`` seeds (20) in the funnel fails
(``LabResult.failure``; a design records it as failed, its angles kept to look at): after a
flow that stopped they are held by an arch over the exit or by the pile grown up into it, and
the disk's pile is then the funnel's; at the flow cap the pile is not complete.  A few seeds
resting on the funnel's wall are not an arch: where counted, full-scale runs ended with 0-7
seeds in the funnel or with 66-1,812, none between (docs/validation/seed-box-full-scale.md,
"The funnel's exit at full scale").
"""
from __future__ import annotations

import math
import time

import numpy as np

import dem
from dem.errors import DemInputError
from dem.labtests.base import LabResult
from dem.labtests.measure import (
    angle_figure_png,
    measure_pile_angle,
    render_silhouette,
    upper_boundary,
)
from dem.labtests.seeds import (
    SeedModel,
    add_seeds,
    body_index,
    draw_orientations,
    draw_scales,
    pour_column,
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
from dem.labtests.sources import PLEXIGLASS, STUDY_B

_B = STUDY_B

# Study B's device, seed (its measured density: the rigid model seed has the seed's own
# volume) and the screening centre of its contact parameters.
SETTINGS: dict[str, Setting] = {
    "box_length": Setting(_B.value("box_length"), "m", "inner length of the box (x) "
                          f"({_B.note('box_length')})"),
    "box_width": Setting(_B.value("box_width"), "m", "inner width of the box (y)"),
    "box_height": Setting(_B.value("box_height"), "m", "height of the box (the settled fill "
                          "must fit)"),
    "outlet_height": Setting(0.060, "m", "height of the outlet at the bottom of the end wall "
                             "(full width), closed by the baffle"),
    "funnel_top_diameter": Setting(0.120, "m", "funnel diameter at the top"),
    "funnel_bottom_diameter": Setting(0.032, "m", "funnel exit diameter"),
    "funnel_height": Setting(0.070, "m", "funnel height"),
    "funnel_gap": Setting(0.010, "m", "funnel top below the box floor"),
    "funnel_offset": Setting(0.030, "m", "funnel axis beyond the end wall (x)", lo=None),
    "disk_diameter": Setting(_B.value("disk_diameter"), "m", "inner diameter of the disk "
                             f"({_B.note('disk_diameter')})"),
    "rim_height": Setting(_B.value("rim_height"), "m", "rim height of the disk", lo=0.0,
                          lo_open=False),
    "drop_height": Setting(0.060, "m", "disk surface below the funnel exit"),
    "sink_depth": Setting(0.030, "m", "sink below the disk surface: seeds whose centre falls "
                          "below it leave the simulation (spilled)"),
    "n_seeds": Setting(_B.value("n_seeds"), "-", "number of seeds poured into the box "
                       f"({_B.note('n_seeds')})", "int", 1, 10_000_000),
    "fill_height": Setting(None, "m", "if given: fill to this height instead of n_seeds "
                           "(count from fill_solid_fraction)", "float?"),
    "fill_solid_fraction": Setting(0.52, "-", "solid fraction of the settled fill (0.517 measured "
                                   "for the default fill), used to turn "
                                   "fill_height into a count", hi=0.74),
    **seed_settings(_B),
    **wall_settings(PLEXIGLASS),
    **rolling_settings(_B),
    **common("count_scale", "shear_modulus_scale", "time_step_fraction", "settle_speed",
             "check_interval"),
    "fill_time_cap": Setting(1.0, "s", "longest simulated time for the fill to settle"),
    "min_flow_time": Setting(0.2, "s", "the flow is not checked for a stop before this time "
                             "after the pull"),
    "flow_time_cap": Setting(4.0, "s", "longest simulated time from the pull to the end"),
    "angle_stop": Setting("off", "-", "a stop on the angles: 'stop' ends the flow when both "
                          "angles have held within angle_stop_tolerance over "
                          "angle_stop_window and the box has lost no seed meanwhile (the "
                          "kinetic-energy stop stays the other way to end); 'record' tracks it "
                          "and reports it in info (angle_stop_*) but runs on; 'off'", "choice",
                          choices=("off", "stop", "record")),
    "angle_stop_tolerance": Setting(0.2, "deg", "angle stop: largest change of either angle "
                                    "over the window"),
    "angle_stop_window": Setting(0.3, "s", "angle stop: simulated time both angles must hold"),
    "angle_stop_box_loss": Setting(0.0, "seeds", "angle stop: most seeds the box may lose "
                                   "over the window", lo_open=False),
    "angle_check_interval": Setting(0.05, "s", "angle stop: simulated time between two "
                                    "measurements of the angles during the flow"),
    "funnel_hold_limit": Setting(20, "seeds", "most seeds the funnel may hold at the end of a "
                                 "run that is data: more is an arch over its exit or a pile on "
                                 "the disk grown up into it, whose angle is the funnel's, and "
                                 "the run fails (a few seeds resting on its wall are not); "
                                 "None: never fail on it (device studies)", "int?", lo=0,
                                 hi=10 ** 9),
    "rest_speed": Setting(0.0, "m/s", "if > 0: both angles are measured on the spheres "
                          "slower than this only, at the end and during the flow, leaving out "
                          "seeds still falling from the funnel or rolling down a flank (info "
                          "then also gives the angles on every sphere); 0: every sphere",
                          lo=0.0, lo_open=False),
    **common("pour_solid_fraction", "pixel_size", "azimuths", "apex_exclude", "toe_exclude"),
    "crest_level": Setting(0.95, "-", "box slope: the crest is the last column within this "
                           "fraction of the fill height", hi=1.0),
    **common("skin_factor", "skin_steps", "sort_interval", "threads"),
    **contact_settings(_B),
}
# The step.  The Rayleigh time of a clump's smallest member ignores that the member carries a
# share of the whole seed.  With Study B's 5-sphere seed an impact takes 9 steps at 80 % of
# that time, its rebound on the wall is 2-4 % below a 20 times smaller step's over random
# impacts (tests/dem/test_clumps.py::test_seed_impact_is_resolved_at_a_large_fraction_of_the_rayleigh_time),
# and both angles stay within their run-to-run spread at issue 21's three points
# (docs/validation/seed-box-full-scale.md, "A longer step").  The other seed models are
# resolved worse at 80 % (4-6 % with 10 spheres, 6-24 % with 2, 3, 4 or 7; a free sphere gains
# energy) and their angles are not measured there: they keep 40 %, the top of SPEC's
# "typically 10-40 %" (benchmarks/step_fraction_impacts.py --set n_spheres=N).
LONG_STEP_FRACTION, SHORT_STEP_FRACTION = 0.8, 0.4
LONG_STEP_SPHERES = 5
# the setting's range; the engine refuses a step above the seed model's own limit
STEP_FRACTION_MAX = 2.5
SETTINGS["time_step_fraction"] = SETTINGS["time_step_fraction"].but(
    default=None, kind="float?",
    meaning=f"fidelity: time step as a fraction of the Rayleigh time of the smallest element; "
    f"None: {LONG_STEP_FRACTION} for the {LONG_STEP_SPHERES}-sphere seed (measured), "
    f"{SHORT_STEP_FRACTION} for any other n_spheres; above 1 as far as the seed model's "
    f"step limit allows (Simulation.step_limit)", hi=STEP_FRACTION_MAX)

PRESETS: dict[str, dict] = {
    "full": {},
    # the reduced seed box (studies/coated_cottonseed_repose_reduced.yaml): 2-sphere seeds, a box 100 x 20 mm
    # filled to 80 mm (about 930 seeds), a 50 mm disk with a 5 mm rim (the few seeds that run
    # out pile up above it), seeds 50 times softer, 30 % of the Rayleigh time, the flow cut at
    # 1.5 s: seconds a run on one core, where full scale takes minutes on two
    # (docs/performance.md, "Lab tests")
    "reduced": {"n_spheres": 2, "box_length": 0.100, "count_scale": 0.4, "fill_height": 0.080,
                "disk_diameter": 0.050, "rim_height": 0.005, "shear_modulus_scale": 0.02,
                "time_step_fraction": 0.3, "flow_time_cap": 1.5, "fill_time_cap": 0.4},
}
# a small device whose flow stops, to read trends from (benchmarks/labtest_trends.py): the
# reduced seeds in a box of the full width, 75 mm long, filled to 60 mm (about 1,300 seeds),
# the height of the outlet (the whole end wall opens at the pull), a Verlet skin of 1.5
# smallest radii (the same angles as 1.0, fewer list builds: docs/labtests.md, "Fidelity
# knobs").  A 30 mm outlet arched at friction 0.5.  The reduced box (20 mm wide, two seed
# lengths) is held by its walls and mostly still drains at its 1.5 s cap.
PRESETS["small"] = {**PRESETS["reduced"], "box_length": 0.075, "count_scale": 1.0,
                    "fill_height": 0.060, "flow_time_cap": 4.0, "skin_factor": 1.5}
# Study B's full device and seed count with the reduced seeds (2 spheres, G x 0.02, 30 % of
# the Rayleigh time), for trends (benchmarks/labtest_trends.py).  The small box's repose
# angle falls from rolling friction 0.09 to 0.17 (a step of seeds held at the outlet's lip
# takes the lower part of its short slope); in the full box it rises (docs/labtests.md, the
# seed box's trends at full_device).
PRESETS["full_device"] = {"n_spheres": 2, "shear_modulus_scale": 0.02, "time_step_fraction": 0.3,
                          "skin_factor": 1.5}

MAX_SOLID_FRACTION = 0.64


class SeedBox(SettingsMixin):
    """Seed-box repose and funnel/disk accumulation test (Study B); see the module docstring.

    ``SeedBox(fidelity="full", **settings)``: every entry of :data:`SETTINGS` (SI units);
    ``fidelity="reduced"`` starts from :data:`PRESETS["reduced"]`.  Bad values raise
    :class:`dem.DemInputError` naming the setting and its allowed range.  ``run(params,
    seed)`` takes the parameters in :attr:`parameters` (SI) and returns a :class:`LabResult`;
    ``measure(positions, radii, velocities)`` measures a stored state (a run's snapshot) again.
    """

    name = "seed_box"
    parameters = CONTACT_PARAMETERS
    SETTINGS = SETTINGS
    PRESETS = PRESETS
    responses = ("repose_angle", "repose_angle_se", "accumulation_angle", "accumulation_angle_sd")
    response_units = {"repose_angle": "deg", "repose_angle_se": "deg", "accumulation_angle": "deg",
                      "accumulation_angle_sd": "deg"}

    def __init__(self, fidelity: str | dict = "full", **settings):
        s = self._resolve(fidelity, settings)
        self.seed_model = SeedModel(s["seed_length"], s["seed_width"], s["seed_thickness"],
                                    s["seed_volume_mean"], s["seed_volume_sd"], s["n_spheres"],
                                    s["volume_truncate"], s["keep_seed_mass"]).validate(self.name)
        if s["time_step_fraction"] is None:
            s["time_step_fraction"] = (LONG_STEP_FRACTION if s["n_spheres"] == LONG_STEP_SPHERES
                                       else SHORT_STEP_FRACTION)
        big = self.seed_model.largest_length
        self._check_geometry(big)
        self.n_seeds = self._seed_count()

    def _err(self, name, why, rng):
        raise DemInputError(f"{self.name}: {name} = {self.settings[name]!r} {why}; allowed range {rng}")

    def _check_geometry(self, big):
        s = self.settings
        for k in ("box_length", "box_width", "box_height", "disk_diameter", "funnel_bottom_diameter"):
            if not s[k] > big:
                self._err(k, f"m is not larger than the largest seed (length {big:.4g} m)",
                          f"({big:.4g}, inf) m")
        if not big < s["outlet_height"] < s["box_height"]:
            self._err("outlet_height", "m must let the largest seed through and stay below the "
                      "box top", f"({big:.4g}, {s['box_height']:g}) m")
        if not s["funnel_top_diameter"] > s["funnel_bottom_diameter"]:
            self._err("funnel_top_diameter", "m must exceed funnel_bottom_diameter",
                      f"({s['funnel_bottom_diameter']:g}, inf) m")
        # the funnel's top circle must cover the outlet's footprint (x = L - outlet depth .. L)
        need = math.hypot(s["funnel_offset"], 0.5 * s["box_width"])
        if not 0.5 * s["funnel_top_diameter"] >= need:
            self._err("funnel_top_diameter", "m does not cover the outlet (box width, "
                      "funnel_offset)", f"[{2 * need:.4g}, inf) m")
        if not s["drop_height"] > s["rim_height"]:
            self._err("drop_height", "m must be above the rim", f"({s['rim_height']:g}, inf) m")

    def _seed_count(self) -> int:
        s = self.settings
        vmean = self.seed_model.template(self.name).volume      # solid volume of the mean seed
        box_area = s["box_length"] * s["box_width"]
        if s["fill_height"] is not None:
            if not s["fill_height"] < s["box_height"]:
                self._err("fill_height", "m is not below the box top", f"(0, {s['box_height']:g}) m")
            n = int(round(s["fill_height"] * box_area * s["fill_solid_fraction"] / vmean))
        else:
            n = s["n_seeds"]
        n_max = int(MAX_SOLID_FRACTION * box_area * s["box_height"] / vmean)
        if n > n_max:
            raise DemInputError(
                f"{self.name}: n_seeds = {n} does not fit in the box ({s['box_length']:g} x "
                f"{s['box_width']:g} x {s['box_height']:g} m) even at a solid fraction of "
                f"{MAX_SOLID_FRACTION}; allowed range [1, {n_max}]")
        return max(1, int(round(n * s["count_scale"])))

    def __repr__(self):
        return f"SeedBox(fidelity={self.fidelity!r})"

    # ------------------------------------------------------------------ geometry
    def _walls(self, sim, wall, width, z_wall):
        """Box (with the baffle), funnel and disk; returns (baffle, layout)."""
        s = self.settings
        L, Wd, ho = s["box_length"], width, s["outlet_height"]
        Rect = dem.Rectangle
        sim.add_wall(Rect(center=(0.5 * L, 0, 0), normal=(0, 0, 1), u=(1, 0, 0), length_u=L,
                          length_v=Wd), wall, name="box_floor")
        sim.add_wall(Rect(center=(0, 0, 0.5 * z_wall), normal=(1, 0, 0), u=(0, 1, 0),
                          length_u=Wd, length_v=z_wall), wall, name="box_back")
        for side, y in (("left", -0.5 * Wd), ("right", 0.5 * Wd)):
            sim.add_wall(Rect(center=(0.5 * L, y, 0.5 * z_wall), normal=(0, 1, 0), u=(1, 0, 0),
                              length_u=L, length_v=z_wall), wall, name=f"box_{side}")
        sim.add_wall(Rect(center=(L, 0, 0.5 * (ho + z_wall)), normal=(1, 0, 0), u=(0, 1, 0),
                          length_u=Wd, length_v=z_wall - ho), wall, name="box_front")
        baffle = sim.add_wall(Rect(center=(L, 0, 0.5 * ho), normal=(1, 0, 0), u=(0, 1, 0),
                                   length_u=Wd, length_v=ho), wall, name="baffle")
        lay = self.layout()
        xf = lay["funnel_x"]
        sim.add_wall(dem.Cone(radius_bottom=0.5 * s["funnel_bottom_diameter"],
                              radius_top=0.5 * s["funnel_top_diameter"], height=s["funnel_height"],
                              base=(xf, 0.0, lay["funnel_bottom_z"])), wall, name="funnel")
        sim.add_wall(dem.Disk(radius=0.5 * s["disk_diameter"], center=(xf, 0.0, lay["disk_z"]),
                              rim_height=s["rim_height"]), wall, name="disk")
        return baffle, lay

    def layout(self) -> dict:
        """Where the funnel and the disk are (m, the frame of the module docstring): the
        funnel axis ``funnel_x`` (at y = 0), the heights of the funnel exit
        ``funnel_bottom_z``, of the disk surface ``disk_z`` and of the sink ``sink_z``."""
        s = self.settings
        z_fbot = -s["funnel_gap"] - s["funnel_height"]
        z_disk = z_fbot - s["drop_height"]
        return {"funnel_x": s["box_length"] + s["funnel_offset"], "funnel_bottom_z": z_fbot,
                "disk_z": z_disk, "sink_z": z_disk - s["sink_depth"]}

    # ------------------------------------------------------------------ run
    def run(self, params: dict | None = None, seed: int = 0) -> LabResult:
        """One virtual test: parameters in (SI), repose and accumulation angles out (deg)."""
        t_wall = time.perf_counter()
        s, given = self._run_settings(params)
        seeds = sub_seeds(seed, 3)
        model = self.seed_model
        template = model.template(self.name)
        n = self.n_seeds
        L = s["box_length"]
        width = s["box_width"] * s["count_scale"]
        if not width > model.largest_length:
            raise DemInputError(
                f"{self.name}: count_scale = {s['count_scale']!r} narrows the box to {width:.4g} m, "
                f"not wider than the largest seed ({model.largest_length:.4g} m); allowed range "
                f"({model.largest_length / s['box_width']:.3g}, 1]")

        sim = dem.Simulation(gravity=(0.0, 0.0, -9.81), threads=s["threads"])
        seed_mat, wall = add_seed_and_wall(sim, s, "plexiglass")

        scales = draw_scales(model, n, seeds[0])
        quats = draw_orientations(n, seeds[1])
        centres, z_top = pour_column(template, scales, quats, "box",
                                     (0.0, -0.5 * width, L, 0.5 * width), 0.0, seeds[2],
                                     s["pour_solid_fraction"], self.name)
        n_elem = add_seeds(sim, seed_mat, template, centres, quats, scales, model.keep_seed_mass)
        z_wall = max(s["box_height"], z_top + 0.01)
        baffle, lay = self._walls(sim, wall, width, z_wall)
        sim.skin = s["skin_factor"] * float(np.min(sim.radii))
        sim.skin_steps = s["skin_steps"]
        try:
            dt = sim.set_time_step(s["time_step_fraction"])
        except DemInputError as e:
            raise DemInputError(f"{self.name}: time_step_fraction = {s['time_step_fraction']!r}: "
                                f"{e}") from None
        sort_while_running(sim, s["sort_interval"])
        settle = dict(rms_speed=s["settle_speed"], check_every=s["check_interval"])

        # fill
        fill_settled = sim.run_until_settled(max_time=s["fill_time_cap"], **settle)
        t_fill = sim.time
        P, Rr = sim.positions, sim.radii
        fill_height = _surface_height(P, Rr, L, width, s["pixel_size"])
        if float(np.max(P[:, 2] + Rr)) > s["box_height"]:
            raise DemInputError(
                f"{self.name}: n_seeds = {n} does not fit: the settled fill reaches "
                f"{float(np.max(P[:, 2] + Rr)):.4g} m, above box_height = {s['box_height']:g} m")
        fill_solid_fraction = float(template.volume * np.sum(scales ** 3)
                                    / (L * width * fill_height))

        # pull the baffle; run until the flow has stopped
        baffle.remove_at(sim.time)
        # seeds that fell past the disk are out of the test: neither response sees them, and
        # one falling at 1 m/s carries the energy of 5,272 seeds at 14 mm/s: counted, it would
        # hold a run whose slope and pile had long stopped.  At the sink they leave the
        # simulation.
        sim.add_recorder(s["check_interval"], lambda sm: sm.remove_below(lay["sink_z"]))
        k = n_elem // n
        angles = (None if s["angle_stop"] == "off" else
                  _AngleStop(self, s, lay, L, width, sim.time, k))
        flow_stopped = sim.run_until_settled(max_time=s["flow_time_cap"],
                                             min_time=s["min_flow_time"], above=lay["disk_z"],
                                             until=angles, **settle)
        t_flow = sim.time - t_fill

        # measure
        P, Rr = sim.positions, sim.radii
        V = sim.velocities
        n_left = sim.n_particles // k
        seed_of = np.repeat(np.arange(n_left), k)
        def count(mask):
            return float(np.unique(seed_of[mask]).size)
        held = count(self.in_funnel(P))
        failure = self._funnel_failure(held, flow_stopped)
        try:
            repose, accum, in_box = self._angles(P, Rr, s, lay, L, width, V)
        except RuntimeError as exc:
            # no pile to measure: say why, if the funnel kept the seeds
            why = self._funnel_failure(held, flow_stopped, pile=False)
            raise RuntimeError(why or str(exc)) from None
        rho = np.hypot(P[:, 0] - lay["funnel_x"], P[:, 1])
        below_disk = P[:, 2] < lay["disk_z"]
        disk_region = (rho <= 0.5 * s["disk_diameter"]) & (P[:, 2] >= lay["disk_z"]) & \
            (P[:, 2] < lay["funnel_bottom_z"])
        steps = sim.stats.steps
        info = {
            "sim_time": sim.time, "steps": float(steps), "time_step": dt,
            "wall_seconds": time.perf_counter() - t_wall,
            "engine_seconds": sim.stats.wall_seconds, "list_rebuilds": float(sim.stats.rebuilds),
            "sphere_steps_per_second": (sim.stats.sphere_steps
                                        / max(sim.stats.wall_seconds, 1e-12)),
            "n_seeds": float(n), "n_spheres_total": float(n_elem), "spheres_per_seed": float(k),
            "box_width_simulated": width, "pour_column_top": z_top,
            "fill_time": t_fill, "fill_settled": float(fill_settled), "fill_height": fill_height,
            "fill_solid_fraction": fill_solid_fraction,
            "flow_time": t_flow, "flow_stopped": float(flow_stopped),
            "seeds_in_box": count(in_box), "seeds_in_funnel": held,
            "seeds_on_disk": count(disk_region),
            "seeds_spilled": count(below_disk) + sim.stats.removed // k,
            "seeds_removed": float(sim.stats.removed // k),
            "accumulation_pile_height": float(np.mean([v.height for v in accum.views])),
            "seed": float(seed),
        }
        curves = {}
        if s["rest_speed"] > 0.0:
            rep_all, acc_all, _ = self._angles(P, Rr, s, lay, L, width)
            info.update(repose_angle_all_spheres=float(rep_all.angle),
                        accumulation_angle_all_spheres=float(acc_all.angle),
                        spheres_moving_at_end=float(np.sum(~_at_rest(V, s))))
        if angles is not None:
            info.update(angles.info())
            curves["angles_during_flow"] = np.array(angles.series, float).reshape(-1, 4)
        snapshot = {"positions": P, "radii": Rr, "velocities": sim.velocities,
                    "body": body_index(sim, n, n_elem)}
        return LabResult(
            failure=failure,
            responses={"repose_angle": float(repose.angle), "repose_angle_se": float(repose.sd),
                       "accumulation_angle": float(accum.angle),
                       "accumulation_angle_sd": float(accum.sd)},
            snapshot=snapshot,
            images={"repose_angle": angle_figure_png(repose),
                    "accumulation_angle": angle_figure_png(accum)},
            curves=curves, info=info)

    def _funnel_failure(self, held: float, flow_stopped: bool, pile: bool = True) -> str:
        """Why a run that ends with ``held`` seeds in the funnel is not data ("" if it is);
        ``pile`` False: no pile formed on the disk at all."""
        s = self.settings
        limit = s["funnel_hold_limit"]
        if limit is None or held <= limit:
            return ""
        head = (f"{self.name}: {held:.0f} seeds in the funnel at the end, more than "
                f"funnel_hold_limit = {limit}")
        if not flow_stopped:
            why = f", when the flow was cut at flow_time_cap = {s['flow_time_cap']:g} s"
            then = "the disk's pile is not complete"
        else:
            why = (f", held there by an arch over its {1e3 * s['funnel_bottom_diameter']:.4g} mm "
                   f"exit" + (" or by the pile on the disk grown up into it" if pile else ""))
            then = "the disk's pile is the funnel's, not the seed's"
        return f"{head}{why}: {then if pile else 'no pile formed on the disk'}"

    def in_funnel(self, positions) -> np.ndarray:
        """Which of the spheres at ``positions`` (N, 3) m are in the funnel (between its top
        and its exit).  Seeds there after a flow that stopped are held: an arch, or a pile on
        the disk grown up into the exit (``info["seeds_in_funnel"]`` of a run counts them)."""
        z = np.asarray(positions, float)[:, 2]
        return (z < -self.settings["funnel_gap"] + 1e-9) & (z >= self.layout()["funnel_bottom_z"])

    def measure(self, positions, radii, velocities=None, azimuths=None) -> dict:
        """Both angles of a state of this device measured again, as the end of :meth:`run`
        measures them: ``{"repose_angle": PileAngle, "accumulation_angle": PileAngle}``.

        ``positions`` (N, 3) m and ``radii`` (N,) m of the member spheres, ``velocities``
        (N, 3) m/s (needed only with ``rest_speed`` > 0): a run's ``LabResult.snapshot``
        holds all three.  ``azimuths`` (deg) other side views of the pile on the disk than the
        setting's, checked as the setting is.  The state must come from a box with this
        box's geometry settings; the contact parameters do not enter the measurement.
        Raises :class:`dem.DemInputError` for arrays of the wrong shape and when an angle
        cannot be measured (no slope in the box, no pile above the rim).
        """
        s = dict(self.settings)
        if azimuths is not None:
            s["azimuths"] = tuple(self.SETTINGS["azimuths"].check(self.name, "azimuths",
                                                                  tuple(azimuths)))
        P = np.asarray(positions, float)
        if P.ndim != 2 or P.shape[1] != 3 or P.shape[0] == 0:
            raise DemInputError(f"{self.name}: positions must be an (N, 3) array of sphere "
                                f"centres (m), got shape {P.shape}")
        n = P.shape[0]
        Rr = np.asarray(radii, float)
        if Rr.shape != (n,):
            raise DemInputError(f"{self.name}: radii must have shape ({n},) like positions, "
                                f"got {Rr.shape}")
        V = None
        if velocities is not None:
            V = np.asarray(velocities, float)
            if V.shape != (n, 3):
                raise DemInputError(f"{self.name}: velocities must have shape ({n}, 3) like "
                                    f"positions, got {V.shape}")
        elif s["rest_speed"] > 0.0:
            raise DemInputError(f"{self.name}: rest_speed = {s['rest_speed']:g} m/s measures "
                                "the spheres at rest only: give the velocities")
        try:
            repose, accum, _ = self._angles(P, Rr, s, self.layout(), s["box_length"],
                                            s["box_width"] * s["count_scale"], V)
        except RuntimeError as exc:
            raise DemInputError(str(exc)) from None
        return {"repose_angle": repose, "accumulation_angle": accum}

    def _angles(self, P, Rr, s, lay, L, width, V=None):
        """(repose, accumulation, in_box mask) of a state: the slope in the box and the pile
        above the disk's rim (:func:`dem.measure_pile_angle` results), on the spheres at rest
        (slower than ``rest_speed``; all when V, the sphere velocities, is None or the
        setting is 0); in_box marks every sphere in the box, at rest or not.  RuntimeError
        if either angle cannot be measured."""
        in_box = ((P[:, 0] >= 0) & (P[:, 0] <= L) & (np.abs(P[:, 1]) <= 0.5 * width)
                  & (P[:, 2] >= 0))
        rest = np.ones(P.shape[0], bool) if V is None else _at_rest(V, s)
        slope = in_box & rest
        try:
            repose = measure_pile_angle(P[slope], Rr[slope], pixel_size=s["pixel_size"],
                                        azimuths=(90.0,), axis_center=(0.0, 0.0), kind="slope",
                                        apex_exclude=s["apex_exclude"],
                                        toe_exclude=s["toe_exclude"],
                                        crest_level=s["crest_level"], floor_z=0.0)
        except ValueError as exc:
            raise RuntimeError(f"{self.name}: the slope left in the box could not be measured "
                               f"({exc})") from None
        rim_top = lay["disk_z"] + s["rim_height"]
        rho = np.hypot(P[:, 0] - lay["funnel_x"], P[:, 1])
        on_disk = ((rho <= 0.5 * s["disk_diameter"] + 2.0 * Rr) & (P[:, 2] + Rr > rim_top)
                   & (P[:, 2] < lay["funnel_bottom_z"]) & rest)
        if on_disk.sum() < 5:
            raise RuntimeError(f"{self.name}: no pile above the disk's rim ({int(on_disk.sum())} "
                               "spheres); too few seeds ran out of the box to fill the disk")
        try:
            accum = measure_pile_angle(P[on_disk], Rr[on_disk], pixel_size=s["pixel_size"],
                                       azimuths=s["azimuths"], axis_center=(lay["funnel_x"], 0.0),
                                       apex_exclude=s["apex_exclude"],
                                       toe_exclude=s["toe_exclude"], floor_z=rim_top, kind="cone")
        except ValueError as exc:
            raise RuntimeError(f"{self.name}: the pile on the disk could not be measured ({exc}); "
                               f"{int(on_disk.sum())} spheres above the rim") from None
        return repose, accum, in_box


class _AngleStop:
    """The stop on what the run is for, asked by :meth:`dem.Simulation.run_until_settled` at
    every check: every ``angle_check_interval`` it measures both angles as the end of the
    run does; it fires when, over the last ``angle_stop_window``, neither angle moved by
    more than ``angle_stop_tolerance`` and the box lost at most ``angle_stop_box_loss``
    seeds.  A state that cannot be measured (no pile above the rim yet) starts the window
    again.  With ``angle_stop="record"`` it keeps the first firing and lets the run go on to
    the kinetic-energy stop; either way the series of measurements is kept (``series``:
    time after the pull s, repose deg, accumulation deg, seeds in the box), so that other
    tolerances and windows can be judged from one run."""

    def __init__(self, test, s, lay, L, width, t_pull, spheres_per_seed):
        self.test, self.s, self.lay, self.L, self.width = test, s, lay, L, width
        self.t_pull, self.k = t_pull, spheres_per_seed
        self.series: list[tuple[float, float, float, float]] = []
        self.window: list[tuple[float, float, float, float]] = []
        self.fired: tuple[float, float, float] | None = None
        self.measure_seconds = 0.0

    def __call__(self, sim) -> bool:
        s = self.s
        t = sim.time - self.t_pull
        # the checks come every check_interval (up to a step): half of one is the slack
        if self.series and t < (self.series[-1][0] + s["angle_check_interval"]
                                - 0.5 * s["check_interval"]):
            return False
        t0 = time.perf_counter()
        try:
            rep, acc, in_box = self.test._angles(sim.positions, sim.radii, s, self.lay, self.L,
                                                 self.width, sim.velocities)
            row = (t, float(rep.angle), float(acc.angle), in_box.sum() / self.k)
        except RuntimeError:
            row = (t, math.nan, math.nan, math.nan)
        self.measure_seconds += time.perf_counter() - t0
        self.series.append(row)
        if math.isnan(row[1]):
            self.window.clear()
            return False
        self.window.append(row)
        win = s["angle_stop_window"]
        while len(self.window) > 1 and self.window[1][0] <= t - win + 1e-9:
            self.window.pop(0)
        a = np.array(self.window)
        tol = s["angle_stop_tolerance"]
        if not (a[0, 0] <= t - win + 1e-9 and np.ptp(a[:, 1]) <= tol and np.ptp(a[:, 2]) <= tol
                and a[0, 3] - a[:, 3].min() <= s["angle_stop_box_loss"]):
            return False
        if self.fired is None:
            self.fired = row[:3]
        return s["angle_stop"] == "stop"

    def info(self) -> dict:
        f = self.fired
        nan = math.nan
        return {"angle_stop_fired": float(f is not None),
                "angle_stop_time": f[0] if f else nan,
                "angle_stop_repose": f[1] if f else nan,
                "angle_stop_accumulation": f[2] if f else nan,
                "angle_measurements": float(len(self.series)),
                "angle_measure_seconds": self.measure_seconds}


def _at_rest(V, s):
    """Spheres slower than ``rest_speed`` (all of them when the setting is 0)."""
    if not s["rest_speed"] > 0.0:
        return np.ones(V.shape[0], bool)
    return np.einsum("ij,ij->i", V, V) < s["rest_speed"] ** 2


def _surface_height(P, R, length, width, px) -> float:
    """Median height of the upper boundary of the box fill seen along y (m)."""
    sel = (P[:, 0] >= 0) & (P[:, 0] <= length) & (np.abs(P[:, 1]) <= 0.5 * width)
    img, s0, h_top = render_silhouette(P[sel, 0], P[sel, 2], R[sel], px, floor_z=0.0)
    top = upper_boundary(img)
    h = h_top - (top[top >= 0] + 0.5) * px
    return float(np.median(h))
