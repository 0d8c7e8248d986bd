"""Conditions with uncertainties: hand values, first-order errors against Monte Carlo,
the inverse (targets -> missing conditions) and its round trip, bad input.

Hand computation (first order, independent errors): E_V = eta gd a^3 / K_B with
K_B = E h^3 / (12 (1 - nu^2)), so
(sigma_EV / E_V)^2 = (s_eta/eta)^2 + (s_gd/gd)^2 + (3 s_a/a)^2 + (s_E/E)^2 + (3 s_h/h)^2
                     + (2 nu s_nu / (1 - nu^2))^2.
The paper's disk (tests/test_conditions.py) at gd = 0.5 1/s with a = 11.4 +- 0.2 mm,
h = 180 +- 5 um: sqrt((3*0.2/11.4)^2 + (3*5/180)^2) = sqrt(0.052632^2 + 0.083333^2)
= 0.098563, so E_V = 3.089639 +- 0.304527.
"""

import math

import numpy as np
import pytest

from sheetlab.cli import main
from sheetlab.conditions import estimate_conditions
from sheetlab.uncertain import Quantity

PAPER = dict(young_pa=370e3, thickness_m=180e-6, poisson=0.5, radius_m=11.4e-3,
             viscosity_pa_s=1.0, density_kg_m3=1200.0)


def test_hand_values_and_first_order_errors():
    r = estimate_conditions(**{**PAPER, "radius_m": (11.4e-3, 0.2e-3),
                               "thickness_m": (180e-6, 5e-6)}, shear_rate_per_s=0.5,
                            monte_carlo=False)
    assert r.ev.value == pytest.approx(3.089639, rel=1e-6)
    assert r.ev.err == pytest.approx(3.089639 * 0.098563, rel=1e-4)
    # Ca = eta gd a / G, G = E h / (2 (1 + nu)): (0.2/11.4)^2 + (5/180)^2 -> 0.032855
    assert r.ca.value == pytest.approx(2.567568e-4, rel=1e-6)
    assert r.ca.err == pytest.approx(2.567568e-4 * math.hypot(0.2 / 11.4, 5 / 180), rel=1e-4)
    # Re = rho gd a^2 / eta: 2 s_a / a
    assert r.reynolds.err == pytest.approx(0.077976 * 2 * 0.2 / 11.4, rel=1e-4)
    assert r.mc_samples == 0 and r.solved == ()


def test_poisson_error_enters_through_its_derivative():
    nu, s = 0.3, 0.02
    r = estimate_conditions(**{**PAPER, "poisson": (nu, s)}, shear_rate_per_s=0.5,
                            monte_carlo=False)
    assert r.ev.rel == pytest.approx(2 * nu * s / (1 - nu ** 2), rel=1e-5)
    assert r.ca.rel == pytest.approx(s / (1 + nu), rel=1e-5)


@pytest.mark.parametrize("rel", [0.01, 0.03])
def test_first_order_agrees_with_monte_carlo_for_small_errors(rel):
    r = estimate_conditions(**{**PAPER, "radius_m": (11.4e-3, rel * 11.4e-3),
                               "thickness_m": (180e-6, rel * 180e-6)}, shear_rate_per_s=0.5,
                            monte_carlo=True, n_samples=40_000, seed=1)
    # the Monte Carlo std of 40k draws is itself known to ~0.4 %; the linearisation of
    # a^3 h^-3 adds O(rel^2)
    assert r.ev.err_mc == pytest.approx(r.ev.err, rel=0.01 + 10 * rel ** 2)
    assert r.ca.err_mc == pytest.approx(r.ca.err, rel=0.01 + 10 * rel ** 2)
    assert r.notes == ()


def test_large_errors_run_the_monte_carlo_and_show_the_skew():
    """10 % on h: E_V ~ h^-3 is skewed upward; the draws' 68 % interval is asymmetric
    about the central value, and the note says the first-order error is off."""
    r = estimate_conditions(**{**PAPER, "thickness_m": (180e-6, 18e-6)}, shear_rate_per_s=0.5,
                            seed=3)
    assert r.mc_samples > 0
    ev = r.ev
    assert ev.rel == pytest.approx(0.3, rel=1e-4)
    assert (ev.hi_mc - ev.value) > 1.3 * (ev.value - ev.lo_mc)
    # lognormal-like check: h ~ N(1, 0.1), E_V ~ h^-3; the exact quantiles of h^-3
    h16, h84 = 1 - 0.1, 1 + 0.1
    assert ev.hi_mc / ev.value == pytest.approx(h16 ** -3, rel=0.02)
    assert ev.lo_mc / ev.value == pytest.approx(h84 ** -3, rel=0.02)
    assert any(n.startswith("ev: the first-order error") for n in r.notes)


def test_seeded_monte_carlo_is_reproducible():
    kw = {**PAPER, "radius_m": (11.4e-3, 1e-3)}
    a = estimate_conditions(**kw, shear_rate_per_s=0.5, seed=7)
    b = estimate_conditions(**kw, shear_rate_per_s=0.5, seed=7)
    assert a.ev == b.ev and a.seed == 7


def test_inverse_shear_rate_for_ev_matches_the_hand_value():
    r = estimate_conditions(ev=47.0, **PAPER)
    assert r.solved == ("shear_rate_per_s",)
    assert r["shear_rate_per_s"].value == pytest.approx(7.606064, rel=1e-6)
    assert r.reynolds.value == pytest.approx(1.18618, rel=1e-5)
    assert any("Reynolds number 1.19" in n for n in r.notes)


@pytest.mark.parametrize("solve, targets", [
    (("shear_rate_per_s",), ("ev",)),
    (("radius_m",), ("ev",)),
    (("viscosity_pa_s",), ("ca",)),
    (("radius_m", "shear_rate_per_s"), ("ev", "ca")),
    (("young_pa", "thickness_m"), ("ev", "ca")),
])
def test_round_trip_forward_then_back(solve, targets):
    rng = np.random.default_rng(5)
    base = dict(young_pa=rng.uniform(1e4, 1e6), thickness_m=rng.uniform(5e-5, 5e-4),
                poisson=rng.uniform(0.2, 0.5), radius_m=rng.uniform(2e-3, 2e-2),
                viscosity_pa_s=rng.uniform(0.1, 10.0), shear_rate_per_s=rng.uniform(0.1, 10.0))
    fwd = estimate_conditions(**base, monte_carlo=False)
    given = {k: v for k, v in base.items() if k not in solve}
    back = estimate_conditions(**{t: fwd[t].value for t in targets}, **given,
                               monte_carlo=False)
    assert set(back.solved) == set(solve)
    for k in solve:
        assert back[k].value == pytest.approx(base[k], rel=1e-10)
    assert back.ev.value == pytest.approx(fwd.ev.value, rel=1e-10)
    assert back.ca.value == pytest.approx(fwd.ca.value, rel=1e-10)


def test_inverse_errors_propagate_from_the_target():
    """gd = E_V K_B / (eta a^3): 5 % on E_V and 1 % on a -> sqrt(5^2 + 3^2) %."""
    r = estimate_conditions(ev=(47.0, 2.35), **{**PAPER, "radius_m": (11.4e-3, 0.114e-3)},
                            monte_carlo=False)
    assert r["shear_rate_per_s"].rel == pytest.approx(math.hypot(0.05, 0.03), rel=1e-4)
    # and E_V itself comes back as the target, with its own error
    assert r.ev.value == pytest.approx(47.0) and r.ev.err == pytest.approx(2.35, rel=1e-4)


@pytest.mark.parametrize("kwargs, match", [
    (dict(foo=1.0), "unknown condition 'foo'"),
    (dict(radius_m=-1.0, viscosity_pa_s=1.0, shear_rate_per_s=1.0,
          bending_stiffness_n_m=1.0, shear_modulus_n_per_m=1.0), "radius_m must be > 0"),
    (dict(PAPER, poisson=0.7, shear_rate_per_s=1.0), "poisson"),
    (dict(PAPER), "shear_rate_per_s missing"),
    (dict(PAPER, shear_rate_per_s=1.0, bending_stiffness_n_m=1e-7), "not both"),
    (dict(ev=1.0, ca=1.0, radius_m=1e-2, young_pa=1e5, thickness_m=1e-4, poisson=0.3),
     "same combination"),
    (dict(radius_m=1e-2, viscosity_pa_s=1.0, shear_rate_per_s=1.0), "material is missing"),
    (dict(PAPER, shear_rate_per_s="1+-x"), "NUMBER\\+-ERROR"),
])
def test_bad_input_raises_value_error(kwargs, match):
    with pytest.raises(ValueError, match=match):
        estimate_conditions(**kwargs)


def test_quantity_parse():
    assert Quantity.parse("11.4+-0.2") == Quantity(11.4, 0.2)
    assert Quantity.parse("11.4 ± 0.2") == Quantity(11.4, 0.2)
    assert Quantity.parse("50+-2%") == Quantity(50.0, 1.0)
    assert Quantity.parse("3") == Quantity(3.0, 0.0)
    with pytest.raises(ValueError):
        Quantity.parse("3+-")
    with pytest.raises(ValueError):
        Quantity(1.0, -1.0)


def test_cli_forward_and_inverse(capsys):
    assert main(["conditions", "--young-kpa", "370", "--thickness-um", "180+-5", "--poisson",
                 "0.5", "--radius-mm", "11.4+-0.2", "--viscosity", "1", "--density", "1200",
                 "--shear-rate", "0.5", "--quiet"]) == 0
    out = capsys.readouterr()
    assert out.err == ""
    line = out.out.strip()
    assert len(line.splitlines()) == 1 and line.startswith("sheetlab conditions: ")
    assert "E_V = 3.09 +- 0.3" in line
    assert main(["conditions", "--ev", "47", "--young-kpa", "370", "--thickness-um", "180",
                 "--poisson", "0.5", "--radius-mm", "11.4", "--viscosity", "1",
                 "--quiet"]) == 0
    assert "shear rate = 7.606 1/s" in capsys.readouterr().out


@pytest.mark.parametrize("argv, match", [
    (["--radius-mm", "11.4+-x", "--viscosity", "1"], "--radius-mm"),
    (["--radius-mm", "11.4", "--viscosity", "1", "--bending-stiffness", "1e-7",
      "--shear-modulus", "20"], "shear_rate_per_s missing"),
    (["--radius-mm", "-1", "--viscosity", "1", "--shear-rate", "1",
      "--bending-stiffness", "1e-7", "--shear-modulus", "20"], "radius_m must be > 0"),
])
def test_cli_bad_input_one_line_exit_2(capsys, argv, match):
    assert main(["conditions", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and match in err
