"""The seed box's stop on its angles (``angle_stop``): the rule on a scripted series of
measurements, where the answer is known, and a real run that it must not change."""
from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from dem.labtests import SeedBox
from dem.labtests.seed_box import _AngleStop

SETTINGS = {"angle_stop": "stop", "angle_stop_tolerance": 0.2, "angle_stop_window": 0.3,
            "angle_stop_box_loss": 0.0, "angle_check_interval": 0.05, "check_interval": 0.01}


class Scripted:
    """Stands in for the test's measurement: angles and box count as a function of time."""

    def __init__(self, script, k=2):
        self.script, self.k = script, k

    def _angles(self, P, R, s, lay, L, width, V=None):
        rep, acc, n_box = self.script(self.now)
        if rep is None:
            raise RuntimeError("no pile above the rim")
        return (SimpleNamespace(angle=rep), SimpleNamespace(angle=acc),
                np.ones(int(round(n_box * self.k)), bool))


def first_stop(script, t_end=3.0, **over):
    """Drive the tracker at checks every 0.01 s; the time it fires (or None) and itself."""
    test = Scripted(script)
    stop = _AngleStop(test, {**SETTINGS, **over}, {}, 0.1, 0.05, t_pull=0.0, spheres_per_seed=2)
    sim = SimpleNamespace(time=0.0, positions=None, radii=None, velocities=None)
    for i in range(1, int(round(t_end / 0.01)) + 1):
        sim.time = test.now = i * 0.01
        if stop(sim):
            return sim.time, stop
    return None, stop


def test_fires_one_window_after_the_angles_and_the_box_stop_moving():
    # both angles fall until t = 1.0 s and then hold; the box loses seeds until 1.0 s
    def script(t):
        m = min(t, 1.0)
        return 45.0 - 5.0 * m, 30.0 - 3.0 * m, 1000 - 200 * m
    t, stop = first_stop(script)
    # samples at 0.01 + 0.05 j: the first still one is at 1.01 s, the window covered at 1.31
    assert t == pytest.approx(1.31, abs=1e-6)
    assert stop.fired[1] == pytest.approx(40.0) and stop.fired[2] == pytest.approx(27.0)


def test_an_angle_that_creeps_faster_than_the_tolerance_holds_the_run():
    # repose creeps 1 deg/s (0.3 deg a window > 0.2): never fires; at 0.5 deg/s it fires
    t, _ = first_stop(lambda t: (40.0 - 1.0 * t, 27.0, 900))
    assert t is None
    t, _ = first_stop(lambda t: (40.0 - 0.5 * t, 27.0, 900))
    assert t is not None


def test_a_box_still_losing_seeds_holds_the_run_unless_the_loss_is_allowed():
    # angles fixed, one seed leaves the box every 0.1 s
    def script(t):
        return 40.0, 27.0, 900 - math.floor(t / 0.1)
    assert first_stop(script)[0] is None
    assert first_stop(script, angle_stop_box_loss=3.0)[0] is not None


def test_a_state_that_cannot_be_measured_starts_the_window_again():
    # samples at 0.01, 0.06, ...; still from 0.51 s on, which fires at 0.81 s, but the
    # sample at 0.81 s finds no pile above the rim: the window starts at 0.86, fires at 1.16
    def script(t):
        if abs(t - 0.81) < 1e-6:
            return None, None, None
        return 40.0 + 10.0 * max(0.5 - t, 0.0), 27.0, 900
    assert first_stop(lambda t: (40.0 + 10.0 * max(0.5 - t, 0.0), 27.0, 900))[0] == \
        pytest.approx(0.81, abs=1e-6)
    t, stop = first_stop(script)
    assert t == pytest.approx(1.16, abs=1e-6)
    series = np.array(stop.series)
    assert np.isnan(series[:, 1]).sum() == 1
    # measurements every angle_check_interval
    assert np.allclose(np.diff(series[:, 0]), 0.05, atol=1e-6)


def test_record_keeps_the_first_firing_and_runs_on():
    # the first sample at 0.01 s, the window covered at 0.31 s
    t, stop = first_stop(lambda t: (40.0, 27.0, 900), angle_stop="record")
    assert t is None and stop.fired[0] == pytest.approx(0.31, abs=1e-6)
    assert stop.info()["angle_stop_fired"] == 1.0


def test_recording_the_angles_leaves_the_run_as_it_is():
    """The tracker only reads the state: a run that records it gives the same bits."""
    kw = dict(fidelity="reduced", flow_time_cap=0.4, fill_time_cap=0.2, threads=1)
    off = SeedBox(**kw).run({}, seed=3)
    rec = SeedBox(angle_stop="record", **kw).run({}, seed=3)
    assert rec.responses == off.responses
    curve = rec.curves["angles_during_flow"]
    assert curve.shape[1] == 4 and curve.shape[0] == rec.info["angle_measurements"] > 0
    assert "angles_during_flow" not in off.curves and "angle_stop_fired" not in off.info
