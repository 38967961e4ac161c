"""The pymunk reference engine against closed forms: restitution, friction per contact, N-gon impacts,
convergence in N, the seed cases, masses.

Each test prints every measurement before it asserts. Rigid-body formulas (docs/theory.md) are written
out here, independently of the code under test.
"""

import math

import numpy as np
import pytest

from edem import run_engine
from edem._case import case_from_dict, load_case
from edem._errors import EngineRefusal
from edem_reference.pymunk_engine import build, run
from tests.conftest import CASES

A, B, DENSITY = 0.014142135623730952, 0.0070710678118654745, 2650.0  # a/b = 2, the area of a 1 cm circle
DT, V0 = 1e-5, 1.0
PENETRATION = 0.05 * V0 * DT  # how deep the lowest vertex is at the step it first touches


def ngon(a, b, n):
    """The documented N-gon: (a cos t_i, b sin t_i), t_i = 2π(i + ½)/N."""
    t = 2.0 * np.pi * (np.arange(n) + 0.5) / n
    return np.column_stack([a * np.cos(t), b * np.sin(t)])


def lowest_two(a, b, n, theta):
    """Offset (x, y) from the centre of the N-gon's lowest vertex at tilt theta, and the next one's rise."""
    c, s = math.cos(theta), math.sin(theta)
    world = ngon(a, b, n) @ np.array([[c, s], [-s, c]])
    order = np.argsort(world[:, 1])
    return world[order[0]], world[order[1], 1] - world[order[0], 1]


def floor_case(body, restitution, duration, dt=None, gravity=(0.0, -9.81), friction=0.0, wall_friction=None):
    wall = {"point": [0.0, 0.0], "normal": [0.0, 1.0]}
    if wall_friction is not None:
        wall["friction"] = wall_friction
    data = {"name": "pymunk_test", "duration": duration, "gravity": list(gravity),
            "contact": {"stiffness": 1e7, "restitution": restitution, "friction": friction},
            "walls": [wall], "bodies": [body]}
    if dt is not None:
        data["dt"] = dt
    return case_from_dict(data)


def ngon_drop(n, theta, e=0.8, steps_to_contact=100, **friction):
    """A tilted ellipse falling at V0 without gravity, its N-gon's lowest vertex PENETRATION deep at the step
    it first touches; that vertex's offset from the centre, and the next vertex's rise above it."""
    vertex, rise = lowest_two(A, B, n, theta)
    gap = steps_to_contact * V0 * DT - PENETRATION
    body = {"shape": "ellipse", "a": A, "b": B, "density": DENSITY, "position": [0.0, gap - vertex[1]],
            "angle": math.degrees(theta), "velocity": [0.0, -V0]}
    case = floor_case(body, e, duration=(steps_to_contact + 50) * DT, dt=DT, gravity=(0.0, 0.0), **friction)
    return case, vertex, rise


def first_impact(result):
    return next(i for i in result.impacts if i["other"] == "wall:0" and i["post"] is not None)


def rigid_frictionless(d, m, inertia, v0, e):
    """A rigid body hitting a frictionless floor at a point d to the side of its centre: vx, vy, ω after."""
    p_n = (1.0 + e) * v0 / (1.0 / m + d * d / inertia)
    return {"vx": 0.0, "vy": -v0 + p_n / m, "omega": d * p_n / inertia}


def rigid_coulomb(d, h, m, inertia, v0, e, mu):
    """With Coulomb friction μ, contact at (d, −h) from the centre; also μ_crit, above which it sticks."""
    mu_crit = abs(d) * h / (inertia / m + h * h)
    mu_eff = min(mu, mu_crit)
    p_n = (1.0 + e) * v0 / (1.0 / m + (d * d - mu_eff * abs(d) * h) / inertia)
    p_t = -math.copysign(mu_eff * p_n, d)
    return {"vx": p_t / m, "vy": -v0 + p_n / m, "omega": (d * p_n + h * p_t) / inertia}, mu_crit


@pytest.mark.parametrize("e", [0.5, 0.8])
def test_circle_rebounds_with_restitution(e):
    body = {"shape": "circle", "a": 0.01, "density": DENSITY, "position": [0.0, 0.012]}
    case = floor_case(body, e, duration=0.05)
    imp = first_impact(run(case))
    ratio = -imp["post"]["vy"] / imp["pre"]["vy"]
    print(f"circle, e = {e}: v0 = {-imp['pre']['vy']:.6f} m/s, vy+/v0 = {ratio:.6f} "
          f"(error {ratio / e - 1:+.3e}), vx+ = {imp['post']['vx']:.1e}, w+ = {imp['post']['omega']:.1e}")
    assert ratio == pytest.approx(e, rel=5e-3)


def test_tilted_ngon_matches_vertex_theory():
    """a/b = 2, tilt 30°, N = 64, frictionless: post vx, vy, ω against rigid-body theory for the contact
    vertex's lever arm, within 1e-3 of V0 (ω scaled by V0/b)."""
    n, e = 64, 0.8
    case, vertex, rise = ngon_drop(n, math.radians(30.0), e)
    result = run(case, n)
    imp = first_impact(result)
    m, inertia = case.bodies[0].mass, case.bodies[0].inertia
    theory = rigid_frictionless(vertex[0], m, inertia, V0, e)
    errors = {k: abs(imp["post"][k] - theory[k]) / (V0 / B if k == "omega" else V0) for k in theory}
    print(f"N = {n}: contact vertex at d = {vertex[0] * 1e3:+.5f} mm, next vertex {rise * 1e6:.2f} µm higher "
          f"(penetration at first touch {PENETRATION * 1e6:.2f} µm); contact {imp['t_start']:.5f}-"
          f"{imp['t_end']:.5f} s")
    for k in theory:
        print(f"  {k:5s} pymunk {imp['post'][k]:+.9f} theory {theory[k]:+.9f} error {errors[k]:.2e} (scaled)")
    assert rise > 10 * PENETRATION  # one vertex touches
    assert imp["pre"]["vy"] == pytest.approx(-V0, abs=1e-12)
    assert max(errors.values()) < 1e-3


@pytest.mark.parametrize("friction,wall_friction", [(0.1, None), (0.5, None), (0.5, 0.0)])
def test_friction_is_set_per_contact(friction, wall_friction):
    """a/b = 2, tilt 30°, N = 64: μ = 0.1 slides, μ = 0.5 sticks (μ_crit ≈ 0.42 at the vertex), and a wall's
    own friction 0 overrides the contact's 0.5. Post state against rigid Coulomb theory for the contact
    vertex, within 1e-6 of V0 at the engine's iterations; pymunk's default 10 is printed beside."""
    mu = friction if wall_friction is None else wall_friction
    case, vertex, _ = ngon_drop(64, math.radians(30.0), friction=friction, wall_friction=wall_friction)
    body = case.bodies[0]
    theory, mu_crit = rigid_coulomb(vertex[0], -vertex[1], body.mass, body.inertia, V0, 0.8, mu)
    post = first_impact(run(case, 64))["post"]
    post10 = first_impact(run(case, 64, iterations=10))["post"]
    errors = {k: abs(post[k] - theory[k]) / (V0 / B if k == "omega" else V0) for k in theory}
    print(f"contact μ {friction}, wall μ {wall_friction}: effective μ {mu}, μ_crit {mu_crit:.4f}")
    for k in theory:
        print(f"  {k:5s} pymunk {post[k]:+.9f} (10 iterations {post10[k]:+.9f}) theory {theory[k]:+.9f} "
              f"error {errors[k]:.2e} (scaled)")
    assert max(errors.values()) < 1e-6


def test_first_impact_spin_converges_to_the_ellipse():
    """ω after the first impact against the true ellipse's rigid-body value as N grows. The tilt puts the
    ellipse's lowest point at parametric angle t* = 240°, a sixth of a vertex spacing from the nearest vertex
    (on alternate sides) for every N = 2^k ≥ 8, so the lever-arm error, first order in that offset, falls
    as 1/N without scatter."""
    e = 0.8
    theta = math.atan(B / (math.sqrt(3.0) * A))  # tan t* = (b/a)·cot θ = tan 240°
    h = math.sqrt(A * A * math.sin(theta) ** 2 + B * B * math.cos(theta) ** 2)
    d_true = -(A * A - B * B) * math.sin(theta) * math.cos(theta) / h
    k2 = (A * A + B * B) / 4.0
    omega_true = (1.0 + e) * V0 * d_true / (k2 + d_true * d_true)
    print(f"tilt {math.degrees(theta):.4f}°: ellipse d = {d_true * 1e3:+.5f} mm, ω = {omega_true:+.6f} rad/s")
    print("    N  d_vertex/mm  rise/µm  ω pymunk     ω vertex theory  |ω - ω_ellipse|  error·N")
    ns, errs = [8, 16, 32, 64, 128], []
    for n in ns:
        case, vertex, rise = ngon_drop(n, theta, e)
        omega = first_impact(run(case, n))["post"]["omega"]
        at_vertex = rigid_frictionless(vertex[0], case.bodies[0].mass, case.bodies[0].inertia, V0, e)["omega"]
        errs.append(abs(omega - omega_true))
        print(f"  {n:3d}  {vertex[0] * 1e3:+.6f}  {rise * 1e6:7.2f}  {omega:+.6f}  {at_vertex:+.6f}"
              f"      {errs[-1]:.4e}      {errs[-1] * n:.3f}")
        assert rise > 10 * PENETRATION
        assert abs(omega - at_vertex) < 1e-3 * V0 / B
    slope = np.polyfit(np.log(ns), np.log(errs), 1)[0]
    print(f"fitted slope {slope:.3f}; error(8)/error(128) = {errs[0] / errs[-1]:.2f}")
    assert np.all(np.diff(errs) < 0)
    assert errs[-1] * 10 < errs[0]


@pytest.mark.parametrize("path", CASES, ids=lambda p: p.stem)
def test_seed_cases_run(path):
    case = load_case(path)
    try:
        result = run_engine("pymunk", case)
    except EngineRefusal as exc:
        print(f"{case.name}: refused: {exc}")
        assert str(exc)
        return
    tr, params = result.trajectory, result.parameters
    closed = [i for i in result.impacts if i["post"] is not None]
    print(f"{case.name}: {result.steps} steps of {result.dt:.3e} s in {result.wall_time_s:.2f} s, "
          f"{len(result.impacts)} impacts ({len(closed)} closed), final {result.final}")
    print(f"  N = {params['resolution']}, {result.engine_version}, masses {params['mass_source']}")
    assert all(np.all(np.isfinite(tr[c])) for c in tr)
    assert closed and all(i["pre"] is not None for i in result.impacts)
    assert all(np.isfinite(list(i["post"].values())).all() for i in closed)
    assert [f["body"] for f in result.final] == list(range(len(case.bodies)))
    assert all(np.isfinite([f[k] for k in ("x", "y", "angle", "vx", "vy", "omega")]).all()
               for f in result.final)
    assert params["resolution"] == 64 and result.engine == "pymunk:64"
    assert params["pymunk_version"] and params["chipmunk_version"]


def polygon_mass_moment(vertices, density):
    """Area·density and the moment about the origin of a counter-clockwise polygon (shoelace sums)."""
    x, y = vertices.T
    x1, y1 = np.roll(x, -1), np.roll(y, -1)
    cross = x * y1 - x1 * y
    area = cross.sum() / 2.0
    second = (cross * (x * x + x * x1 + x1 * x1 + y * y + y * y1 + y1 * y1)).sum() / 12.0
    return density * area, density * second


def test_mass_override():
    n = 16
    body = {"shape": "ellipse", "a": A, "b": B, "density": DENSITY, "position": [0.0, 0.02], "angle": 30.0}
    case = floor_case(body, 0.8, duration=0.01)
    spec = case.bodies[0]
    true_body = build(case, n, own_mass=False).bodies[0]
    own_body = build(case, n, own_mass=True).bodies[0]
    verts = ngon(A, B, n)
    m_poly, i_poly = polygon_mass_moment(verts, DENSITY)
    print(f"case:    m = {spec.mass:.12e} kg, I = {spec.inertia:.12e} kg m²")
    print(f"pymunk:  m = {true_body.mass:.12e} kg, I = {true_body.moment:.12e} kg m² (own_mass=False)")
    print(f"polygon: m = {m_poly:.12e} kg, I = {i_poly:.12e} kg m² (shoelace, N = {n})")
    print(f"pymunk:  m = {own_body.mass:.12e} kg, I = {own_body.moment:.12e} kg m² (own_mass=True)")
    assert (true_body.mass, true_body.moment) == (spec.mass, spec.inertia)
    assert m_poly == pytest.approx(DENSITY * n / 2 * A * B * math.sin(2 * math.pi / n), rel=1e-12)
    assert own_body.mass == pytest.approx(m_poly, rel=1e-12)
    assert own_body.moment == pytest.approx(i_poly, rel=1e-12)
    given = np.array([tuple(v) for v in next(iter(own_body.shapes)).get_vertices()])
    assert len(given) == n and np.abs(given[:, None, :] - verts[None]).max(axis=2).min(axis=1).max() < 1e-15
    params = run(case, n, own_mass=True).parameters
    print(f"parameters: own_mass {params['own_mass']}, {params['mass_source']}, masses {params['masses']}")
    assert params["own_mass"]
    assert (params["masses"], params["inertias"]) == ([own_body.mass], [own_body.moment])
