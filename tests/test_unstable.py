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
