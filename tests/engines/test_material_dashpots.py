"""The materials' dashpots of the YADE adapters' mass-model mode (no per-step hook): YADE's series rule
1/cn = 1/cn_1 + 1/cn_2 gives the core's 2ζ√(k m*) between equal bodies and for a body of the mean cn on a
wall."""

import math

import pytest

from edem._case import load_case
from edem_reference.yade_engine import PER_STEP_MAX_BODIES, material_dashpots
from edem_reference.yade_levelset import contact_mass_scale
from tests.conftest import ROOT

CASES_DIR = ROOT / "validation" / "cases"


def series(c1, c2):
    return 1.0 / (1.0 / c1 + 1.0 / c2)


def test_series_rule_gives_the_translational_dashpot():
    case = load_case(CASES_DIR / "pour_circles.toml")
    assert len(case.bodies) > PER_STEP_MAX_BODIES
    zeta, kn = 0.2, case.contact.stiffness
    spec = {"per_step": False, "contact": {"zeta": zeta, "kn": kn}, "bodies": [{} for _ in case.bodies],
            "walls": [{} for _ in case.walls]}
    assert material_dashpots(case, spec)
    body = case.bodies[0]
    cn = spec["bodies"][0]["cn"]
    assert series(cn, cn) == pytest.approx(2.0 * zeta * math.sqrt(kn * body.mass / 2.0), rel=1e-12)
    mean = sum(b["cn"] for b in spec["bodies"]) / len(spec["bodies"])
    assert series(mean, spec["walls"][0]["cn"]) == pytest.approx(mean / math.sqrt(2.0), rel=1e-12)


def test_per_step_spec_keeps_its_dashpots():
    case = load_case(CASES_DIR / "pour_circles.toml")
    spec = {"per_step": True, "bodies": [{}], "walls": [{}]}
    assert material_dashpots(case, spec) == "" and spec == {"per_step": True, "bodies": [{}], "walls": [{}]}


def test_contact_mass_scale():
    assert contact_mass_scale(load_case(CASES_DIR / "pour_circles.toml")) == pytest.approx(1.0)
    assert 0.8 < contact_mass_scale(load_case(CASES_DIR / "pour_ellipses.toml")) < 0.95
