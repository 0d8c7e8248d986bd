"""Physical conditions <-> dimensionless numbers, checked against hand computation.

Hand computation for the paper's disk (E = 370 kPa, h = 180 um, nu = 0.5,
a = 11.4 mm) in glycerol (eta = 1 Pa s, rho = 1200 kg/m^3):

- K_B = 370e3 * (180e-6)**3 / (12 * (1 - 0.25)) = 2.157840e-6 / 9 = 2.397600e-7 N m
- G   = 370e3 * 180e-6 / (2 * 1.5) = 66.6 / 3 = 22.2 N/m
- a**3 = 1.481544e-6 m^3, so at gamma_dot = 0.5 1/s:
  E_V = 1 * 0.5 * 1.481544e-6 / 2.3976e-7 = 3.089639
  Ca  = 1 * 0.5 * 0.0114 / 22.2 = 2.567568e-4
  Re  = 1200 * 0.5 * 1.2996e-4 / 1 = 0.077976  (below 0.1: no warning)
- E_V = 47 needs gamma_dot = 47 * 2.3976e-7 / 1.481544e-6 = 7.606064 1/s,
  where Re = 1200 * 7.606064 * 1.2996e-4 = 1.18618 (the paper's "Re of order 1").
"""

import warnings

import pytest

from sheetlab.conditions import (
    PAPER_FLUID,
    PAPER_MATERIAL,
    Fluid,
    Material,
    ReynoldsWarning,
    conditions,
    shear_rate_for_ev,
)


def test_paper_material_hand_values():
    assert PAPER_MATERIAL.bending_stiffness_n_m == pytest.approx(2.3976e-7, rel=1e-12)
    assert PAPER_MATERIAL.shear_modulus_n_per_m == pytest.approx(22.2, rel=1e-12)
    c = conditions(PAPER_MATERIAL, PAPER_FLUID, 0.5)
    assert c.ev == pytest.approx(3.089639, rel=1e-6)
    assert c.ca == pytest.approx(2.567568e-4, rel=1e-6)
    assert c.reynolds == pytest.approx(0.077976, rel=1e-6)
    assert c.time_scale_s == 2.0
    assert c.force_scale_n == pytest.approx(0.5 * 0.0114 ** 2)


def test_ev47_shear_rate_and_reynolds_warning():
    gd = shear_rate_for_ev(PAPER_MATERIAL, PAPER_FLUID, 47.0)
    assert gd == pytest.approx(7.606064, rel=1e-6)
    with pytest.warns(ReynoldsWarning, match="Reynolds number 1.19"):
        c = conditions(PAPER_MATERIAL, PAPER_FLUID, gd)
    assert c.reynolds == pytest.approx(1.18618, rel=1e-5)
    # a larger threshold silences it
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        conditions(PAPER_MATERIAL, PAPER_FLUID, gd, re_max=2.0)


@pytest.mark.parametrize("ev", [1e-3, 3.0, 14.0, 47.0, 64.0, 1e4])
def test_round_trip_ev(ev):
    m = Material(young_pa=1e6, thickness_m=1e-4, poisson=0.3, radius_m=5e-3)
    f = Fluid(viscosity_pa_s=10.0, density_kg_m3=1e3)
    c = conditions(m, f, shear_rate_for_ev(m, f, ev), re_max=float("inf"))
    assert c.ev == pytest.approx(ev, rel=1e-13)
    # the other numbers follow from E_V by fixed material ratios
    assert c.ca / c.ev == pytest.approx(m.bending_stiffness_n_m
                                        / (m.shear_modulus_n_per_m * m.radius_m ** 2), rel=1e-13)


def test_sheet_params_matches():
    c = conditions(PAPER_MATERIAL, PAPER_FLUID, 0.5)
    p = c.sheet_params()
    assert (p.ev, p.ca, p.kb_ratio) == (c.ev, c.ca, 1.09)


@pytest.mark.parametrize("kwargs, match", [
    (dict(young_pa=-1, thickness_m=1e-4, poisson=0.3, radius_m=1e-2), "young_pa"),
    (dict(young_pa=1e5, thickness_m=0, poisson=0.3, radius_m=1e-2), "thickness_m"),
    (dict(young_pa=1e5, thickness_m=1e-4, poisson=0.6, radius_m=1e-2), "poisson"),
    (dict(young_pa=1e5, thickness_m=1e-4, poisson=0.3, radius_m=float("nan")), "radius_m"),
])
def test_material_validation(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Material(**kwargs)


def test_fluid_and_rate_validation():
    with pytest.raises(ValueError, match="viscosity"):
        Fluid(viscosity_pa_s=0, density_kg_m3=1e3)
    with pytest.raises(ValueError, match="shear_rate"):
        conditions(PAPER_MATERIAL, PAPER_FLUID, -1.0)
    with pytest.raises(ValueError, match="ev"):
        shear_rate_for_ev(PAPER_MATERIAL, PAPER_FLUID, 0.0)
