"""The seed box's measurement on the spheres at rest (``rest_speed``): on a built state whose
answer is known (a 35 deg slope in the box, a 28 deg cone on the disk), seeds still moving are
left out of both angles and counted in the box, and a run reports both readings."""
from __future__ import annotations

import numpy as np
import pytest

from dem.errors import DemInputError
from dem.labtests import SeedBox
from tests.dem.test_measure import cone_of_spheres

R = 0.0006


def built_state(box):
    """(P, R, V, layout, moving rows): a slope and a cone of still spheres, and two groups
    of moving ones: a seed rolling 3 mm above the cone's flank, one sliding above the slope."""
    s = box.settings
    L, W = s["box_length"], s["box_width"]
    rng = np.random.default_rng(1)
    n = 20000
    x = rng.random(n) * L
    y = (rng.random(n) - 0.5) * (W - 2 * R)
    top = np.minimum(0.06, 0.005 + (L - x) * np.tan(np.radians(35.0)))
    z = np.maximum(top - R - rng.random(n) ** 4 * top * 0.5, R)
    lay = {"funnel_x": L + 0.03, "disk_z": -0.2, "funnel_bottom_z": -0.14}
    rim_top = lay["disk_z"] + s["rim_height"]
    pile = cone_of_spheres(28.0, base_radius=0.5 * s["disk_diameter"], r=R, centre=(0.0, 0.0))
    pile += [lay["funnel_x"], 0.0, rim_top]
    k = np.arange(12)
    rho = 0.022
    h = (0.5 * s["disk_diameter"] - rho) * np.tan(np.radians(28.0))
    rolling = np.c_[lay["funnel_x"] + rho + 0.0012 * (k % 4), 0.0012 * (k // 4),
                    np.full(12, rim_top + h + 0.003)]
    xs = 0.6 * L
    sliding = np.c_[xs + 0.0012 * (k % 4), 0.0012 * (k // 4),
                    np.full(12, 0.005 + (L - xs) * np.tan(np.radians(35.0)) + 0.003)]
    P = np.r_[np.c_[x, y, z], pile, rolling, sliding]
    V = np.zeros_like(P)
    V[-24:-12] = (-0.5, 0.0, -0.3)      # down the flank
    V[-12:] = (0.2, 0.0, -0.14)         # down the slope
    return P, np.full(len(P), R), V, lay, np.arange(len(P) - 24, len(P))


def test_moving_seeds_are_left_out_of_both_angles_and_counted_in_the_box():
    box = SeedBox(fidelity="reduced", rest_speed=0.1)
    s = box.settings
    P, Rr, V, lay, moving = built_state(box)
    still = np.setdiff1d(np.arange(len(P)), moving)
    L, W = s["box_length"], s["box_width"]
    rep, acc, in_box = box._angles(P, Rr, s, lay, L, W, V)
    rep_still, acc_still, _ = box._angles(P[still], Rr[still], s, lay, L, W)
    # at rest: the same spheres as the state without the moving ones, so the same numbers
    assert rep.angle == rep_still.angle and acc.angle == acc_still.angle
    assert rep.angle == pytest.approx(35.0, abs=1.0) and acc.angle == pytest.approx(28.0, abs=1.0)
    assert in_box.sum() == 20000 + 12             # the sliding seed is still in the box
    # every sphere (no velocities, or rest_speed 0): the rolling seed bends the cone's fit
    _, acc_all, _ = box._angles(P, Rr, s, lay, L, W)
    _, acc_off, _ = box._angles(P, Rr, {**s, "rest_speed": 0.0}, lay, L, W, V)
    assert acc_all.angle == acc_off.angle and abs(acc_all.angle - acc.angle) > 0.5
    # faster than every moving sphere: nothing is left out
    _, acc_fast, _ = box._angles(P, Rr, {**s, "rest_speed": 1.0}, lay, L, W, V)
    assert acc_fast.angle == acc_all.angle


def test_a_run_at_rest_speed_reports_the_reading_on_every_sphere_too():
    kw = dict(fidelity="reduced", flow_time_cap=0.4, fill_time_cap=0.2, threads=1)
    off = SeedBox(**kw).run({}, seed=3)
    rest = SeedBox(rest_speed=0.1, **kw).run({}, seed=3)
    # the simulation is the same; only the reading differs, and the info says by how much
    assert rest.info["steps"] == off.info["steps"]
    assert rest.info["accumulation_angle_all_spheres"] == off.responses["accumulation_angle"]
    assert rest.info["repose_angle_all_spheres"] == off.responses["repose_angle"]
    assert rest.info["spheres_moving_at_end"] > 0
    assert "accumulation_angle_all_spheres" not in off.info
    assert "spheres_moving_at_end" not in off.info


def test_rest_speed_must_not_be_negative():
    with pytest.raises(DemInputError, match=r"rest_speed = -0.1 is outside the allowed range \[0, inf\) m/s"):
        SeedBox(fidelity="reduced", rest_speed=-0.1)
