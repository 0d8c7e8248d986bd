"""Unstable branch: the bisection brackets a known threshold to the asked precision,
reports a missing bracket, and a real probe of a stiff sheet decays."""

from __future__ import annotations

import math

import pytest

import sheetlab.unstable as unstable
from sheetlab.sweep import SweepCase


@pytest.mark.parametrize("threshold", [0.0123, 0.0437, 0.21])
def test_bisection_brackets_the_threshold(monkeypatch, threshold):
    calls = []

    def fake_probe(case, *, t_probe):
        calls.append(case.amplitude)
        return ("flaps" if case.amplitude >= threshold else "decays"), 1.0

    monkeypatch.setattr(unstable, "probe", fake_probe)
    r = unstable.bisect_unstable(30.0, lo=0.005, hi=0.3, rel=0.1)
    assert r.dz0_low < threshold <= r.dz0_high
    assert r.dz0_high / r.dz0_low - 1 <= 0.1
    # geometric halving: about log2(log(60) / log(1.1)) steps after the two ends
    assert r.n_probes == len(calls) <= 2 + math.ceil(math.log2(math.log(60) / math.log(1.1)))
    assert r.note == ""


def test_bisection_says_when_there_is_no_bracket(monkeypatch):
    monkeypatch.setattr(unstable, "probe", lambda case, *, t_probe: ("decays", t_probe))
    r = unstable.bisect_unstable(5.0)
    assert math.isnan(r.dz0_low) and math.isnan(r.dz0_high) and "does not reach" in r.note
    monkeypatch.setattr(unstable, "probe", lambda case, *, t_probe: ("flaps", 1.0))
    r = unstable.bisect_unstable(50.0, lo=0.01)
    assert math.isnan(r.dz0_low) and r.dz0_high == 0.01 and "below" in r.note
    with pytest.raises(ValueError):
        unstable.bisect_unstable(50.0, lo=0.3, hi=0.1)


def test_a_stiff_sheet_probe_decays():
    case = SweepCase(ev=1.0, perturbation="c-shape", amplitude=0.1, n_rings=3, t_end=60.0,
                     save_every=0.25)
    outcome, t = unstable.probe(case, t_probe=60.0)
    assert outcome == "decays" and t < 60.0
    with pytest.raises(ValueError, match="c-shape"):
        unstable.probe(SweepCase(ev=1.0, perturbation="random", amplitude=0.1, n_rings=3),
                       t_probe=1.0)


# --- probe independence on a normal form with a known unstable branch -----------------------
# dr/dt = mu r + r^3 - r^5: for -1/4 < mu < 0 the flat state r = 0 is stable, r_u^2 =
# (1 - sqrt(1 + 4 mu)) / 2 is the unstable branch (a saddle-node with the stable branch
# r_s^2 = (1 + sqrt(1 + 4 mu)) / 2 at mu = -1/4); for mu > 0 r = 0 itself is unstable and
# every start grows, so a "threshold" found with a finite probe is the probe's.

def _normal_form_probe(mu):
    from scipy.integrate import solve_ivp

    r_flap = 0.9 * math.sqrt((1 + math.sqrt(1 + 4 * mu)) / 2)   # near the stable branch

    def flaps_within(r0, t_probe):
        if r0 >= r_flap:
            return True
        def up(t, r):
            return r[0] - r_flap
        up.terminal, up.direction = True, 1

        def down(t, r):
            return r[0] - r0 / 20
        down.terminal, down.direction = True, -1
        sol = solve_ivp(lambda t, r: mu * r + r ** 3 - r ** 5, (0.0, t_probe), [r0],
                        events=(up, down), rtol=1e-10, atol=1e-14)
        return sol.t_events[0].size > 0
    return flaps_within


@pytest.mark.parametrize("mu", [-0.1, -0.05, -0.2])
def test_a_real_branch_does_not_move_with_the_probe(mu):
    r_u = math.sqrt((1 - math.sqrt(1 + 4 * mu)) / 2)
    res = unstable.probe_independence(_normal_form_probe(mu), 1e-5, 0.6,
                                      t_probes=(300, 600, 1200), rel=0.05)
    assert res.verdict == "branch", res
    for lo, hi in zip(res.lows, res.highs):
        assert lo < r_u <= hi and hi / lo - 1 <= 0.05
    assert abs(res.drift) < 1e-6
    # a "flaps" at 300 is reused at 600 and 1200: fewer runs than three bisections
    assert res.n_probes < 3 * (2 + math.ceil(math.log2(math.log(0.6e5) / math.log(1.05))))


@pytest.mark.parametrize("mu", [0.004, 0.002])
def test_a_slow_growth_is_reported_as_the_probes(mu):
    res = unstable.probe_independence(_normal_form_probe(mu), 1e-6, 0.4,
                                      t_probes=(300, 600, 1200), rel=0.05)
    assert res.verdict == "probe", res
    assert res.highs[0] > res.highs[1] > res.highs[2]        # longer probe: smaller start
    # the amplitude that reaches flapping within t_probe goes as exp(-mu t_probe)
    assert res.drift == pytest.approx(-mu, rel=0.1)


def test_no_bracket_and_the_sheet_wrapper(monkeypatch):
    res = unstable.probe_independence(lambda x, t: False, 1e-3, 0.3, t_probes=(300, 600))
    assert res.verdict == "no bracket" and "does not reach" in res.note
    with pytest.raises(ValueError):
        unstable.probe_independence(lambda x, t: True, 1e-3, 0.3, t_probes=(300,))
    fake = _normal_form_probe(-0.1)
    seen = []

    def fake_probe(case, *, t_probe):
        seen.append((case.ev, case.n_rings, case.perturbation, t_probe))
        return ("flaps" if fake(case.amplitude, t_probe) else "decays"), 1.0

    monkeypatch.setattr(unstable, "probe", fake_probe)
    res = unstable.unstable_branch_probes(14.0, lo=1e-5, hi=0.6, n_rings=12)
    assert res.verdict == "branch" and res.t_probes == (300.0, 600.0, 1200.0)
    assert {s[:3] for s in seen} == {(14.0, 12, "c-shape")}


def test_a_bracket_that_stops_moving_is_a_branch_and_one_below_lo_is_the_probes():
    # a threshold that a 300-unit probe overestimates but 600 and 1200 agree on
    res = unstable.probe_independence(lambda x, t: x >= (0.06 if t < 600 else 0.05), 1e-4, 0.3,
                                      rel=0.05)
    assert res.verdict == "branch" and res.lows[1] == res.lows[2]
    # a threshold falling as exp(-0.01 t_probe) that leaves the bracket at the longest probe
    res = unstable.probe_independence(lambda x, t: x >= 0.3 * math.exp(-0.01 * t), 1e-5, 0.9,
                                      rel=0.05)
    assert math.isnan(res.lows[2]) and res.verdict == "probe"
    assert res.drift == pytest.approx(-0.01, rel=0.05)
