"""The stiffest mode, the stability limit and the blow-up detector."""

import math

import pytest

from edem.errors import SimulationBlowUp
from edem.simulate import run
from edem.timestep import contact_time, default_dt, omega_max, stability_limit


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


@pytest.mark.parametrize("factor,blows_up", [(0.9, False), (2.0, True)])
def test_stability_limit_is_where_runs_blow_up(make_case, factor, blows_up):
    """A stiff frictionless circle resting on a floor: stable just below the limit, blown up above it."""
    case = make_case(shape="circle", a=0.01, height=0.0, duration=0.02, restitution=0.5, kt_ratio=1e-6)
    dt = factor * stability_limit(case)
    print(f"limit {stability_limit(case):.4g} s, running at {factor} x the limit")
    if blows_up:
        with pytest.raises(SimulationBlowUp, match="energy grew|non-finite"):
            run(case, dt=dt)
    else:
        result = run(case, dt=dt)
        assert abs(result.final[0]["y"] - 0.01) < 1e-3
