"""The core against closed forms: restitution, rigid-body impact, momentum and energy conservation.

Each test prints every measurement before it asserts (Box2D's restitution tests are the model).
"""

import math
from dataclasses import replace

import numpy as np
import pytest

from edem._case import load_case
from edem._observables import angular_momentum, linear_momentum
from edem._readable import run_readable
from edem._state import State
from edem._timestep import contact_time
from tests.conftest import CASES


def first_impact(result, other="wall:0"):
    return next(e for e in result.impacts if e["other"] == other and e["post"] is not None)


@pytest.mark.parametrize("e", [0.5, 0.8])
@pytest.mark.parametrize("shape,angle", [("circle", 0.0), ("ellipse", 0.0), ("ellipse", 90.0)])
def test_central_rebound_equals_restitution(make_case, shape, angle, e):
    """Circles and axis-aligned ellipses: vy⁺/v0 = e within 0.5 % at the default dt (T_c/50). Gravity is off:
    during a contact of T_c ≈ 1 ms it would change vy by g·T_c ≈ 1 % of v0 = 1 m/s."""
    a = 0.01 if shape == "circle" else 0.014142135623730952
    case = make_case(
        shape=shape,
        a=a,
        angle=angle,
        restitution=e,
        height=1e-4,
        duration=0.004,
        velocity=(0.0, -1.0),
        gravity=(0.0, 0.0),
    )
    imp = first_impact(run_readable(case))
    ratio = -imp["post"]["vy"] / imp["pre"]["vy"]
    print(
        f"{shape} {angle}°, e = {e}: vy+/v0 = {ratio:.6f} (error {ratio / e - 1:+.4%}), "
        f"vx+ = {imp['post']['vx']:.2e}, w+ = {imp['post']['omega']:.2e}"
    )
    assert ratio == pytest.approx(e, rel=5e-3)
    assert abs(imp["post"]["vx"]) < 1e-9 and abs(imp["post"]["omega"]) < 1e-6


def rigid_frictionless_drop(a, b, theta, v0, e):
    """Rigid-body impact of an ellipse on a frictionless floor (docs/theory.md), written out here."""
    h = math.sqrt(a * a * math.sin(theta) ** 2 + b * b * math.cos(theta) ** 2)
    d = -(a * a - b * b) * math.sin(theta) * math.cos(theta) / h
    k2 = (a * a + b * b) / 4.0
    kappa = d * d / k2
    return {"vx": 0.0, "vy": v0 * (e - kappa) / (1 + kappa), "omega": (1 + e) * v0 * d / (k2 + d * d)}


@pytest.mark.parametrize("e", [0.5, 0.8])
@pytest.mark.parametrize("ratio", [1.5, 2.0])
def test_tilted_frictionless_impact_matches_rigid_body(make_case, ratio, e):
    """A tilted (30°) frictionless ellipse: post vx, vy, ω within 1 % of v0 (ω scaled by v0/b) of rigid-body
    theory, at a stiffness where the overlap stays below 1 % of b."""
    r = 0.01
    a, b = r * math.sqrt(ratio), r / math.sqrt(ratio)
    case = make_case(
        a=a,
        b=b,
        angle=30.0,
        restitution=e,
        stiffness=1e9,
        height=2e-4,
        duration=0.004,
        velocity=(0.0, -1.0),
        gravity=(0.0, 0.0),
    )
    result = run_readable(case)
    imp = first_impact(result)
    v0 = -imp["pre"]["vy"]
    theory = rigid_frictionless_drop(a, b, math.radians(30.0), v0, e)
    tr = result.trajectory
    overlap = np.max(np.sqrt(a * a * np.sin(tr["angle"]) ** 2 + b * b * np.cos(tr["angle"]) ** 2) - tr["y"])
    errors = {k: abs(imp["post"][k] - theory[k]) / (v0 / b if k == "omega" else v0) for k in theory}
    print(f"a/b = {ratio}, e = {e}: v0 = {v0:.5f} m/s, max overlap {overlap / b:.3%} of b")
    for k in theory:
        print(
            f"  {k:5s} core {imp['post'][k]:+.6f} theory {theory[k]:+.6f} error {errors[k]:.2e} (v0-scaled)"
        )
    assert overlap < 0.01 * b
    assert max(errors.values()) < 0.01


def test_two_ellipse_collision_conserves_momentum():
    case = load_case(next(p for p in CASES if p.stem == "collide_oblique"))
    result = run_readable(case)
    start, end = State.from_case(case), State.from_final(case, result.final)
    p0, p1 = linear_momentum(start), linear_momentum(end)
    l0, l1 = angular_momentum(start), angular_momentum(end)
    scale = float(np.sum(start.mass * np.hypot(*start.vel.T)))
    spins = [f["omega"] for f in result.final]
    print(
        f"momentum {p0} -> {p1} (drift {np.abs(p1 - p0).max() / scale:.2e} of sum m|v|); "
        f"angular momentum {l0:.6e} -> {l1:.6e}; spins after {spins}"
    )
    assert len([i for i in result.impacts if i["other"].startswith("body")]) == 2
    assert np.abs(p1 - p0).max() < 1e-12 * scale
    assert abs(l1 - l0) < 1e-12 * scale * 0.05
    assert min(abs(s) for s in spins) > 1.0  # the oblique impact does make both spin


def test_energy_conserved_to_second_order(make_case):
    """No damping, no friction: a tilted ellipse's energy error over a bounce falls as dt² (velocity Verlet).

    The error of one contact depends on where its start and end fall inside a step (the spring's force has a
    kink at zero overlap), so each dt is run at five phases of the contact start within a step and the worst
    error is taken: that envelope is what scales as dt².
    """
    v0 = 0.2
    probe = make_case(angle=30.0, restitution=1.0, gravity=(0.0, 0.0), velocity=(0.0, -v0))
    tc = contact_time(probe)
    rows = []
    for steps in (20, 40, 80, 160):
        dt = tc / steps
        worst = 0.0
        for phase in (0.1, 0.3, 0.5, 0.7, 0.9):
            gap = (10 + phase) * v0 * dt
            case = make_case(
                angle=30.0,
                restitution=1.0,
                gravity=(0.0, 0.0),
                velocity=(0.0, -v0),
                height=gap,
                duration=gap / v0 + 3 * tc,
                dt=dt,
            )
            result = run_readable(case)
            total = result.energy["total"]
            worst = max(worst, np.abs(total - total[0]).max() / result.energy["kinetic"][0])
        rows.append((dt, worst))
        print(f"dt = T_c/{steps}: worst |E - E0| / E0 over the bounce and five phases = {worst:.3e}")
    dts, errs = np.array(rows).T
    order = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    print(f"fitted order {order:.3f}")
    assert 1.8 < order < 2.3
    assert errs[-1] < 1e-4


@pytest.mark.parametrize("path", CASES, ids=lambda p: p.stem)
def test_seed_cases_run(path):
    case = load_case(path)
    result = run_readable(case)
    tr = result.trajectory
    print(f"{case.name}: {result.steps} steps, {len(result.impacts)} impacts, final {result.final}")
    assert all(np.all(np.isfinite(tr[c])) for c in tr)
    assert result.impacts and result.impacts[0]["post"] is not None


def test_wall_friction_overrides_the_case_default():
    """A wall's own friction replaces the case's: μ = 0.5 on the wall with 0 in [contact] behaves exactly as
    μ = 0.5 in [contact], and differently from a frictionless floor."""
    path = next(p for p in CASES if p.stem == "drop_ar20_mu05")
    case = load_case(path)
    on_wall = replace(
        case,
        contact=replace(case.contact, friction=0.0),
        walls=(replace(case.walls[0], friction=0.5),),
        duration=0.12,
    )
    frictionless = replace(on_wall, walls=(replace(case.walls[0], friction=None),))
    posts = {
        label: first_impact(run_readable(c))["post"]
        for label, c in (
            ("case μ", replace(case, duration=0.12)),
            ("wall μ", on_wall),
            ("no μ", frictionless),
        )
    }
    for label, post in posts.items():
        print(f"{label}: {post}")
    assert posts["wall μ"] == posts["case μ"]
    assert abs(posts["no μ"]["vx"]) < 1e-12 < abs(posts["wall μ"]["vx"])
