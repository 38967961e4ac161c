"""The YADE level-set engine (`yade-levelset:n`), run for real in Debian's YADE: the exact signed distance,
the imposed mass and inertia, a circle's rebound, frictionless tilted drops against rigid-body theory, a
two-ellipse collision's momentum, inclined walls (fixed level-set boxes) against e and the core, and the
errors (bad engine text, a resolution below 4, an inclined wall whose box cannot cover the bodies' reach)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from edem import run_engine
from edem._case import Body, Case, ContactLaw, Wall
from edem._errors import EngineRefusal
from edem._shapes import Shape
from edem_reference.impact_theory import ellipse_floor_drop
from edem_reference.yade_levelset import DEFAULT_RESOLUTION, ellipse_distance, level_set, run
from tests.conftest import ROOT
from tests.core.test_case_errors import GOOD as CASE_TEXT

EDEM = str(Path(sys.executable).with_name("edem"))
DENSITY = 2650.0
STIFFNESS = 1e7
FLOOR = Wall((0.0, 0.0), (0.0, 1.0))
INCLINE = math.radians(20.0)
NORMAL = (-math.sin(INCLINE), math.cos(INCLINE))  # a 20° slope's inward normal
TANGENT = (NORMAL[1], -NORMAL[0])
RESOLUTION_ERROR = 0.005
"""First-impact velocities (and ω times the semi-major axis) at the default n = 40 lie within 0.0042 v0 of
n = 80 on the five seed first impacts (docs/engines/yade-levelset.md). Against rigid-body theory both
engines also carry the finite-stiffness bias of the shared law (the core's: −0.013 v0 in vy at a/b = 2,
60°), measured here with the core on the same case."""


def ellipse(ratio: float) -> Shape:
    """An ellipse of a/b = ratio with the area of a 1 cm circle."""
    b = 0.01 / math.sqrt(ratio)
    return Shape("ellipse", ratio * b, b)


def drop(shape: Shape, tilt_deg: float, e: float = 0.8) -> Case:
    """``shape`` tilted by ``tilt_deg`` 0.1 mm above a frictionless floor at 1 m/s, without gravity."""
    angle = math.radians(tilt_deg)
    height = shape.support(angle, (0.0, -1.0)) + 1e-4
    return Case(name=f"drop_{tilt_deg:g}", description="", duration=2.5e-3, contact=ContactLaw(STIFFNESS, e),
                bodies=(Body(shape, DENSITY, (0.0, height), angle, (0.0, -1.0)),), walls=(FLOOR,),
                gravity=(0.0, 0.0), output_interval=1e-5)


def test_signed_distance_is_exact():
    a, b = 0.02, 0.01
    rng = np.random.default_rng(1)
    x, y = rng.uniform(-2 * a, 2 * a, 200), rng.uniform(-2 * b, 2 * b, 200)
    x[:20], y[:20] = np.linspace(-2 * a, 2 * a, 20), 0.0  # the major axis: the closed-form branch
    t = np.linspace(0.0, 2.0 * np.pi, 100001)
    brute = np.min(np.hypot(a * np.cos(t)[None, :] - x[:, None], b * np.sin(t)[None, :] - y[:, None]), axis=1)
    d = ellipse_distance(a, b, x, y)
    inside = (x / a) ** 2 + (y / b) ** 2 < 1.0
    print(f"max |d| − brute-force distance: {np.max(np.abs(np.abs(d) - brute)):.2e} m")
    assert np.max(np.abs(np.abs(d) - brute)) < 1e-8  # the brute force's own sampling error
    assert np.array_equal(d < 0.0, inside)
    assert np.array_equal(ellipse_distance(b, a, y, x), d)  # a < b: the same field turned


def test_mass_and_inertia_are_the_exact_2d_values():
    shapes = (Shape("circle", 0.01, 0.01), ellipse(2.0), Shape("rectangle", 0.012, 0.006))
    bodies = tuple(Body(s, DENSITY, (0.05 * k, 0.0), 0.3, (0.1, 0.2), 50.0) for k, s in enumerate(shapes))
    case = Case(name="free_spin", description="", duration=1e-3, contact=ContactLaw(STIFFNESS, 0.8),
                bodies=bodies, gravity=(0.0, 0.0))
    result = run(case)
    exact = [(math.pi * 0.01**2, "m r²/2"), (math.pi * shapes[1].a * shapes[1].b, "m(a²+b²)/4"),
             (4 * 0.012 * 0.006, "m(4a²+4b²)/12")]
    for body, held, (area, rule) in zip(bodies, result.parameters["bodies"], exact, strict=True):
        polar = body.inertia / DENSITY
        print(f"{held['shape']}: m = {held['mass']:.9g} kg (exact ρA {DENSITY * area:.9g}), I = "
              f"{held['inertia'][2]:.9g} ({rule} = {body.inertia:.9g}); the grid alone: area "
              f"{held['grid_area'] / area - 1:+.3%}, ∫r²dA {held['grid_polar_moment'] / polar - 1:+.3%}, "
              f"centre {held['grid_centre']}, {held['surface_nodes']} nodes")
        assert held["mass"] == pytest.approx(DENSITY * area, rel=1e-12)
        assert held["inertia"] == pytest.approx([body.inertia] * 3, rel=1e-12)
        assert held["grid_area"] == pytest.approx(area, rel=0.01)  # what imposing the exact values replaces
    for body, final in zip(bodies, result.final, strict=True):
        t = result.steps * result.dt
        assert final["omega"] == pytest.approx(50.0, rel=1e-12)
        assert final["angle"] == pytest.approx(0.3 + 50.0 * t, rel=1e-9)
        assert final["x"] == pytest.approx(body.position[0] + 0.1 * t, rel=1e-9)


@pytest.mark.parametrize("e", [0.5, 0.8])
def test_circle_on_a_wall_rebounds_with_the_case_restitution(e):
    case = drop(Shape("circle", 0.01, 0.01), 0.0, e)
    result = run(case)
    (impact,) = result.impacts
    ratio = impact["post"]["vy"] / -impact["pre"]["vy"]
    print(f"e = {e}: vy+/v0 = {ratio:.6f} ({ratio / e - 1:+.2%}), ω+ = {impact['post']['omega']:.2e}, "
          f"cn = {result.parameters['cn_pairs']}")
    assert ratio == pytest.approx(e, rel=0.01)  # leapfrog dt bias: −0.8 % at e = 0.5 (docs/engines/yade.md)
    assert abs(impact["post"]["omega"]) < 1e-6 and abs(impact["post"]["vx"]) < 1e-9


@pytest.mark.parametrize(("ratio", "tilt"), [(1.5, 30.0), (2.0, 30.0), (2.0, 60.0)])
def test_frictionless_tilted_drop_matches_rigid_body_theory(ratio, tilt):
    shape = ellipse(ratio)
    case = drop(shape, tilt)
    body = case.bodies[0]
    errors = {}
    for spec in ("edem", "yade-levelset"):
        result = run_engine(spec, case)
        first = result.impacts[0]
        v0 = -first["pre"]["vy"]
        rigid = ellipse_floor_drop(shape.a, shape.b, math.radians(tilt), body.mass, body.inertia, v0, 0.8, 0)
        post = first["post"]
        errors[spec] = np.array([post["vx"] / v0, (post["vy"] - rigid["vy"]) / v0,
                                 (post["omega"] - rigid["omega"]) * shape.a / v0])
        print(f"a/b = {ratio}, tilt {tilt}°, {result.engine}: vy+ {post['vy']:.5f} "
              f"(rigid {rigid['vy']:.5f}), ω+ {post['omega']:.3f} (rigid {rigid['omega']:.3f}) rad/s; "
              f"(vx, vy, ω·a) − rigid, / v0: {np.round(errors[spec], 4)}; {result.wall_time_s:.2f} s")
    core, levelset = errors["edem"], errors["yade-levelset"]
    assert np.all(np.abs(levelset) <= np.abs(core) + RESOLUTION_ERROR)
    assert np.all(np.abs(levelset - core) <= RESOLUTION_ERROR)


def test_two_ellipses_collide_conserving_momentum():
    shape = ellipse(2.0)
    bodies = (Body(shape, DENSITY, (-shape.a - 2e-4, 0.0), 0.0, (1.0, 0.2)),
              Body(shape, 2 * DENSITY, (shape.a + 2e-4, 0.003), math.radians(40.0), (-1.0, 0.0), 5.0))
    case = Case(name="ellipse_pair", description="", duration=2.5e-3, contact=ContactLaw(STIFFNESS, 0.8),
                bodies=bodies, gravity=(0.0, 0.0), output_interval=1e-5)
    result = run(case)
    masses = np.array([b.mass for b in bodies])
    before = masses @ np.array([b.velocity for b in bodies])
    after = masses @ np.array([[f["vx"], f["vy"]] for f in result.final])
    drift = np.abs(after - before)
    scale = masses @ np.hypot(*np.array([b.velocity for b in bodies]).T)
    print(f"momentum before {before}, after {after} (drift {drift / scale} of Σm|v|); final {result.final}; "
          f"cn {result.parameters['cn_pairs']}")
    assert {(i["body"], i["other"]) for i in result.impacts} == {(0, "body:1"), (1, "body:0")}
    assert any(abs(f["omega"] - b.spin) > 1.0 for f, b in zip(result.final, bodies, strict=True))  # eccentric
    assert np.all(drift < 1e-12 * scale)


def test_level_set_grid_covers_the_body():
    body = Body(ellipse(2.0), DENSITY, (0.0, 0.0), 0.0)
    ls = level_set(body, 20)
    field = np.array(ls["field"])
    print(f"grid {ls['n']}, h = {ls['spacing']:.4g} m, {ls['nodes']} nodes, field range {field.min():.4g} .. "
          f"{field.max():.4g} m")
    assert ls["spacing"] == pytest.approx(body.shape.b / 20)
    assert field.shape == tuple(ls["n"]) and np.all(field[0] > ls["spacing"]) and np.all(field[-1] > 0.0)
    assert field.min() == pytest.approx(-body.shape.b, rel=1e-12)  # the centre is a grid point


def _edem_run(case_text: str, engine: str, tmp_path: Path) -> subprocess.CompletedProcess:
    path = tmp_path / "case.toml"
    path.write_text(case_text)
    return subprocess.run([EDEM, "run", str(path), "--engine", engine, "--out", str(tmp_path / "out")],
                          capture_output=True, text=True, timeout=600, cwd=ROOT)


@pytest.mark.parametrize("spec", ["yade-levelset:0", "yade-levelset:-1", "yade-levelset:abc"])
def test_bad_resolution_exits_2_naming_the_field(spec, tmp_path):
    proc = _edem_run(CASE_TEXT, spec, tmp_path)
    print(proc.returncode, proc.stderr)
    assert proc.returncode == 2
    assert "--engine" in proc.stderr and spec in proc.stderr
    assert not (tmp_path / "out").exists()


def on_incline(shape: Shape, tilt_deg: float, gravity=(0.0, 0.0), friction: float = 0.0) -> Case:
    """``shape`` tilted by ``tilt_deg`` from the 20° slope, 0.1 mm above it, falling at 1 m/s along −y."""
    angle = INCLINE + math.radians(tilt_deg)
    gap = shape.support(angle, (-NORMAL[0], -NORMAL[1])) + 1e-4
    return Case(name=f"incline_{tilt_deg:g}", description="", duration=2.5e-3,
                contact=ContactLaw(STIFFNESS, 0.8, friction), gravity=gravity, output_interval=1e-5,
                bodies=(Body(shape, DENSITY, (gap * NORMAL[0], gap * NORMAL[1]), angle, (0.0, -1.0)),),
                walls=(Wall((0.0, 0.0), NORMAL),))


def wall_frame(v: dict) -> np.ndarray:
    """(tangential, normal) velocity on the slope."""
    return np.array([v["vx"] * TANGENT[0] + v["vy"] * TANGENT[1], v["vx"] * NORMAL[0] + v["vy"] * NORMAL[1]])


def test_circle_on_an_inclined_wall_rebounds_with_e_and_keeps_its_tangential_velocity():
    case = on_incline(Shape("circle", 0.01, 0.01), 0.0, gravity=(0.0, -9.81))
    result = run(case)
    (impact,) = result.impacts
    assert impact["other"] == "wall:0"
    pre, post = wall_frame(impact["pre"]), wall_frame(impact["post"])
    ratio = post[1] / -pre[1]
    gravity_t = -9.81 * TANGENT[1] * (impact["t_end"] - impact["t_start"] + result.dt)  # pre to post
    slip = post[0] - pre[0] - gravity_t
    node_tilt = 1.0 / (2 * DEFAULT_RESOLUTION)  # the deepest node's normal, off by ≤ half a node spacing
    bound = node_tilt * (post[1] - pre[1])
    print(f"inclined e = 0.8: vn+/vn- = {ratio:.6f} ({ratio / 0.8 - 1:+.2%}); vt {pre[0]:.5f} -> "
          f"{post[0]:.5f}, minus gravity's {gravity_t:.5f}: {slip:+.5f} m/s (bound {bound:.4f}); "
          f"ω+ {impact['post']['omega']:.3f} rad/s; box {result.parameters['walls'][0]['levelset_box']}")
    assert ratio == pytest.approx(0.8, rel=0.01)  # as the axis-aligned rebound test
    assert abs(slip) <= bound


def test_ellipse_on_an_inclined_wall_matches_the_core():
    case = on_incline(ellipse(2.0), 30.0)
    posts = {}
    for spec in ("edem", "yade-levelset"):
        result = run_engine(spec, case)
        first = result.impacts[0]
        posts[spec] = np.array([*wall_frame(first["post"]), first["post"]["omega"] * case.bodies[0].shape.a])
        print(f"a/b = 2 at 30° on the 20° slope, {result.engine}: (vt, vn, ω·a)+ = "
              f"{np.round(posts[spec], 5)} m/s; {result.wall_time_s:.2f} s")
    difference = posts["yade-levelset"] - posts["edem"]
    print(f"yade-levelset − core: {np.round(difference, 5)} (v0 = 1 m/s)")
    assert np.all(np.abs(difference) <= RESOLUTION_ERROR)


def test_inclined_wall_beyond_its_box_reach_is_refused_naming_it():
    case = on_incline(Shape("circle", 0.01, 0.01), 0.0, gravity=(0.0, -9.81))
    long = Case(name="long", description="", duration=1e6, contact=case.contact, bodies=case.bodies,
                walls=(FLOOR, *case.walls), gravity=case.gravity)
    with pytest.raises(EngineRefusal, match=r"wall 1 .*level-set box would have to be") as refusal:
        run(long)
    print(refusal.value)


def test_stick_slip_damping_mass_is_refused():
    """The core's stick/slip dashpot mass changes with the contact's state every step; YADE's cn is set
    once per contact, so the engine refuses the case (exit 4) instead of running another law."""
    case = on_incline(Shape("circle", 0.01, 0.01), 0.0, gravity=(0.0, -9.81))
    case = replace(case, contact=replace(case.contact, damping_mass="stick-slip"))
    with pytest.raises(EngineRefusal, match=r"damping_mass = \"stick-slip\"") as refusal:
        run(case)
    print(refusal.value)


def test_resolution_below_4_exits_2(tmp_path):
    proc = _edem_run(CASE_TEXT, "yade-levelset:2", tmp_path)
    print(proc.returncode, proc.stderr)
    assert proc.returncode == 2
    assert "at least 4" in proc.stderr and not (tmp_path / "out").exists()


def test_inclined_wall_runs_from_the_command_line(tmp_path):
    tilted = CASE_TEXT + "[[walls]]\npoint = [0.0, 0.0]\nnormal = [0.6, 0.8]\nfriction = 0.2\n"  # across y=0
    proc = _edem_run(tilted, "yade-levelset:10", tmp_path)
    assert proc.returncode == 0, proc.stderr
    parameters = json.loads((tmp_path / "out" / "summary.json").read_text())["parameters"]
    print({k: parameters[k] for k in ("resolution", "damping_mass", "cn", "kn", "ks", "zeta")},
          parameters["walls"])
    assert parameters["resolution"] == 10 and parameters["damping_mass"] == "contact"
    box = parameters["walls"][1]
    assert "levelset_box" in box and box["frictionAngle"] == pytest.approx(math.atan(0.2))
