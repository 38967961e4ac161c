"""The stiffest mode, the stability limit and the blow-up detector."""

import math
import tomllib

import pytest

from edem._case import case_from_dict, load_case
from edem._compiled import run_compiled
from edem._errors import CaseError, SimulationBlowUp
from edem._readable import run_readable
from edem._timestep import contact_time, default_dt, omega_max, packing_omega, stability_limit
from tests.conftest import ROOT


def test_omega_max_includes_rotation(make_case):
    """docs/theory.md, an ellipse on a wall: normal √(k(1/m + (a−b)²/I)),
    tangential √(k_t(1 + 4a²/(a²+b²))/m)."""
    case = make_case(angle=30.0)
    body = case.bodies[0]
    a, b, m, inertia = body.shape.a, body.shape.b, body.mass, body.inertia
    k = case.contact.stiffness
    normal = math.sqrt(k * (1 / m + (a - b) ** 2 / inertia))
    tangential = math.sqrt(k * (1 + 4 * a * a / (a * a + b * b)) / m)
    print(f"normal {normal:.6g} rad/s, tangential {tangential:.6g} rad/s, omega_max {omega_max(case):.6g}")
    assert omega_max(case) == pytest.approx(max(normal, tangential), rel=1e-12)
    assert default_dt(case) == pytest.approx(math.pi / max(normal, tangential) / 50, rel=1e-12)
    assert contact_time(case) == pytest.approx(50 * default_dt(case), rel=1e-12)


def test_stiffer_tangential_spring_shortens_dt(make_case):
    assert default_dt(make_case(kt_ratio=10.0)) < default_dt(make_case(kt_ratio=1.0)) / 3


@pytest.mark.parametrize("factor,outcome", [(0.9, "rests"), (2.0, "chatters"), (3.0, "blows up")])
def test_stability_limit_is_where_runs_blow_up(make_case, factor, outcome):
    """A stiff frictionless circle resting on a floor: it rests just below the limit 2(√(1+16ζ²) − 4ζ)/ω.
    Above it the linear map has an eigenvalue below −1 (−3.1 at twice the limit), a mode alternating every
    step, which the clipped force (F ≥ 0) bounds: the contact opens and closes (5 impacts at 2×, the circle
    lifted 0.14 mm) instead of blowing up. Past 2/ω (2.45× here), where the spring alone is unstable, the
    energy grows and the run stops."""
    case = make_case(shape="circle", a=0.01, height=0.0, duration=0.02, restitution=0.5, kt_ratio=1e-6)
    dt = factor * stability_limit(case)
    print(f"limit {stability_limit(case):.4g} s, running at {factor} x the limit")
    if outcome == "blows up":
        with pytest.raises(SimulationBlowUp, match="energy grew|non-finite"):
            run_readable(case, dt=dt)
        return
    result = run_readable(case, dt=dt)
    print(f"{len(result.impacts)} impacts, final y {result.final[0]['y']:.6f} m")
    assert abs(result.final[0]["y"] - 0.01) < 1e-3
    assert (len(result.impacts) == 1) == (outcome == "rests")


def test_circle_rebound_within_a_thousandth_of_e_at_the_default_dt(make_case):
    """A new user's drop: a circle dropped at 1.4 m/s on a floor, e = 0.5, k = 1e9, the default dt
    (T_c/50): vy⁺/v0 within 0.1 % of e (0.49689, −0.6 %, with the half-step dashpot)."""
    case = make_case(shape="circle", a=0.01, height=1e-4, velocity=(0.0, -1.4), stiffness=1e9,
                     restitution=0.5, duration=0.002)
    impact = run_compiled(case).impacts[0]
    ratio = -impact["post"]["vy"] / impact["pre"]["vy"]
    print(f"dt = T_c/{contact_time(case) / default_dt(case):.3g}: vy+/v0 = {ratio:.6f} "
          f"({ratio / 0.5 - 1:+.4%})")
    assert ratio == pytest.approx(0.5, rel=1e-3)


@pytest.mark.parametrize("name", ["pour_ellipses", "pour_circles", "collapse_ellipses", "gas_ellipses"])
def test_packing_limit(name):
    """A mass model's stated limit is its packing's (docs/theory.md): 0.53 × the single-contact limit,
    under the contact networks' measured thresholds 0.84–0.94 ×; a dt of 0.9 × the single-contact limit
    (where the settled circle bed chattered) is refused naming dt. One body on one wall keeps the
    single-contact limit."""
    case = load_case(ROOT / "validation" / "cases" / f"{name}.toml")
    single = stability_limit(case) * packing_omega(case) / omega_max(case)
    ratio = stability_limit(case) / single
    print(f"{name}: single-contact limit {single:.4g} s, packing limit {stability_limit(case):.4g} s "
          f"({ratio:.3f}), default dt {default_dt(case):.4g} s")
    assert 0.45 < ratio < 0.6 and default_dt(case) < stability_limit(case) / 5
    data = tomllib.loads((ROOT / "validation" / "cases" / f"{name}.toml").read_text())
    with pytest.raises(CaseError, match="dt.*stability limit"):
        case_from_dict(dict(data, dt=0.9 * single), case.path)
    drop = load_case(ROOT / "validation" / "cases" / "drop_ar20_mu05.toml")
    assert packing_omega(drop) == 0.0
