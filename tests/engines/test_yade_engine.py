"""The YADE reference engine, run for real in Debian's YADE: restitution and contact time on a wall, the
clump's mass and inertia, a two-body collision, failures reported as errors, and every seed case."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest

from edem import _guards as guards
from edem import run_engine
from edem._case import Body, Case, ContactLaw, Wall, load_case
from edem._errors import EngineFailure, EngineMissing, EngineRefusal
from edem._restitution import clipped_duration, damping_ratio
from edem._shapes import Shape
from edem._timestep import default_dt
from edem_reference.yade_engine import run_circle, run_clump
from tests.conftest import CASES

CIRCLE = Shape("circle", 0.01, 0.01)
ELLIPSE = Shape("ellipse", 0.014142135623730952, 0.0070710678118654745)  # a/b = 2, the area of CIRCLE
DENSITY = 2650.0
STIFFNESS = 1e7
FLOOR = Wall((0.0, 0.0), (0.0, 1.0))


def wall_drop(e: float, dt: float | None = None) -> Case:
    """A circle 0.5 mm above a frictionless floor moving down at 1 m/s, without gravity."""
    return Case(name=f"wall_drop_e{e}", description="", duration=2e-3, contact=ContactLaw(STIFFNESS, e),
                bodies=(Body(CIRCLE, DENSITY, (0.0, 0.0105), 0.0, (0.0, -1.0)),), walls=(FLOOR,),
                gravity=(0.0, 0.0), dt=dt, output_interval=1e-5)


@pytest.mark.parametrize("e", [0.5, 0.8])
def test_circle_on_a_wall_rebounds_with_the_case_restitution(e):
    body = wall_drop(e).bodies[0]
    omega0, zeta = math.sqrt(STIFFNESS / body.mass), damping_ratio(e)
    # YADE's impact lasts while the spheres overlap: the force-clipped contact time plus the c/k it takes
    # the overlap left when the force reaches zero to close at the rebound speed.
    expected = clipped_duration(zeta, omega0) + 2.0 * zeta / omega0
    rows = []
    for dt in (None, math.pi / omega0 / 200):
        result = run_circle(wall_drop(e, dt))
        (impact,) = result.impacts
        ratio = impact["post"]["vy"] / -impact["pre"]["vy"]
        duration = impact["t_end"] - impact["t_start"]
        rows.append((result.dt, ratio, duration))
        print(f"e = {e}, dt = {result.dt:.3e} s: vy+/v0 = {ratio:.6f} ({ratio / e - 1:+.2%}), contact "
              f"{duration * 1e6:.2f} µs against {expected * 1e6:.2f} µs ({duration / expected - 1:+.2%})")
    material = result.parameters["bodies"][0]["material"]
    assert material["cn"] == pytest.approx(2.0 * zeta * math.sqrt(STIFFNESS * body.mass), rel=1e-12)
    assert result.parameters["walls"][0]["material"]["cn"] == 0.0  # counts as absent: the body's cn acts
    for dt, ratio, duration in rows:
        assert ratio == pytest.approx(e, rel=0.01)
        assert abs(duration - expected) <= 2.0 * dt  # k/2 or 2k would be off by +41 % or −29 %


def test_clump_holds_the_ellipse_mass_and_inertia():
    case = Case(name="free_spin", description="", duration=1e-3, contact=ContactLaw(STIFFNESS, 0.8),
                bodies=(Body(ELLIPSE, DENSITY, (0.0, 0.0), 0.3, (0.1, 0.2), 50.0),), gravity=(0.0, 0.0))
    body = case.bodies[0]
    result = run_clump(case, 9)
    held = result.parameters["bodies"][0]
    own = run_clump(case, 9, own_mass=True).parameters["bodies"][0]
    circle = run_circle(case).parameters["bodies"][0]
    print(f"2D ellipse: m = {body.mass:.9g} kg, I = {body.inertia:.9g} kg m²")
    print(f"clump:9 as YADE holds it: m = {held['mass']:.9g}, I = {held['inertia']}")
    print(f"equal-area sphere: m = {circle['mass']:.9g}, I = {circle['inertia']}")
    print(f"YADE's own (own_mass=True): m = {own['mass']:.9g}, I = {own['inertia']}")
    final = result.final[0]
    t = result.steps * result.dt
    print(f"free flight for {t:.3e} s: ω = {final['omega']}, angle = {final['angle']:.12f} "
          f"(expected {0.3 + 50.0 * t:.12f})")
    for values in (held, circle):
        assert values["mass"] == pytest.approx(body.mass, rel=1e-12)
        assert values["inertia"] == pytest.approx([body.inertia] * 3, rel=1e-12)
    assert held["members"] == 9 and circle["members"] == 1
    assert abs(held["centroid_offset"][0]) < 1e-15 and abs(held["centroid_offset"][1]) < 1e-15
    assert own["mass"] < 0.05 * body.mass  # 3D spheres of the same density: a different body altogether
    assert final["omega"] == pytest.approx(50.0, rel=1e-12)
    assert final["angle"] == pytest.approx(0.3 + 50.0 * t, rel=1e-9)
    assert (final["x"], final["y"]) == pytest.approx((0.1 * t, 0.2 * t), rel=1e-9)


def test_two_circles_head_on_conserve_momentum_and_give_the_restitution():
    heavy = 2.0 * DENSITY
    for e in (0.5, 0.8):
        case = Case(name=f"head_on_e{e}", description="", duration=2e-3, contact=ContactLaw(STIFFNESS, e),
                    bodies=(Body(CIRCLE, DENSITY, (-0.0105, 0.0), 0.0, (1.0, 0.0)),
                            Body(CIRCLE, heavy, (0.0105, 0.0), 0.0, (-1.0, 0.0))),
                    gravity=(0.0, 0.0), output_interval=1e-5)
        result = run_circle(case)
        m1, m2 = (b.mass for b in case.bodies)
        f1, f2 = result.final
        ratio = (f2["vx"] - f1["vx"]) / 2.0
        drift = (m1 * f1["vx"] + m2 * f2["vx"]) - (m1 - m2)
        cn = result.parameters["cn_pairs"]["0-1"]
        print(f"e = {e}: (v2 - v1)+/2 = {ratio:.6f} ({ratio / e - 1:+.2%}), momentum drift {drift:.2e} "
              f"kg m/s ({drift / (m1 + m2):.1e} of Σm|v|), cn = {cn:.6g} N s/m")
        assert ratio == pytest.approx(e, rel=0.01)
        assert abs(drift) < 1e-12 * (m1 + m2)
        reduced = m1 * m2 / (m1 + m2)
        assert cn == pytest.approx(2.0 * damping_ratio(e) * math.sqrt(STIFFNESS * reduced), rel=1e-12)
        assert {(i["body"], i["other"]) for i in result.impacts} == {(0, "body:1"), (1, "body:0")}


def test_failures_are_reported_as_engine_errors(tmp_path):
    case = wall_drop(0.8)
    checks = [
        (EngineFailure, "NoSuchYadeEngine", {"extra_engine": "NoSuchYadeEngine"}),  # the worker calls it
        (EngineFailure, "aperiodic", {"extra_engine": "PeriTriaxController"}),  # YADE's own error
        (EngineFailure, "did not finish within 0.3 s", {"timeout": 0.3}),
        (EngineMissing, "apt-get update && apt-get install -y yade", {"python": str(tmp_path / "python3")}),
        (EngineMissing, "apt-get update && apt-get install -y yade", {"yade_py": str(tmp_path / "none")}),
        (EngineMissing, "cannot be imported", {"yade_py": str(tmp_path)}),
    ]
    for error, words, options in checks:
        with pytest.raises(error) as caught:
            run_circle(case, **options)
        print(f"{options} -> {error.__name__}: {caught.value}")
        assert words in str(caught.value)
    tilted = Case(name="tilted", description="", duration=1e-3, contact=ContactLaw(STIFFNESS, 0.8),
                  bodies=case.bodies, walls=(FLOOR, Wall((0.0, -1.0), (0.6, 0.8))))
    with pytest.raises(EngineRefusal, match="wall 1 .* not axis-aligned"):
        run_clump(tilted)
    lying = Case(name="lying", description="", duration=1e-3, contact=ContactLaw(STIFFNESS, 0.8),
                 bodies=(Body(ELLIPSE, DENSITY, (0.0, ELLIPSE.b + 1e-4), 0.0),), walls=(FLOOR,))
    with pytest.raises(EngineRefusal, match="body 0's spheres start .* inside wall 0"):
        run_circle(lying)  # the equal-area circle (r = √(ab)) of an ellipse lying on the floor


@pytest.mark.slow
@pytest.mark.parametrize("spec", ["yade-circle", "yade-clump"])
@pytest.mark.parametrize("path", CASES, ids=[p.stem for p in CASES])
def test_seed_case_runs(path, spec):
    case = load_case(path)
    try:
        result = run_engine(spec, case)
    except EngineRefusal as exc:
        print(f"{case.name} {spec}: refused: {exc}")
        assert str(exc)
        return
    impacts = [(i["other"], i["t_start"], i["t_end"]) for i in result.impacts]
    timing = f"{result.wall_time_s:.1f} s (YADE {result.parameters['yade_run_s']:.1f} s)"
    print(f"{case.name} {result.engine}: {result.steps} steps of {result.dt:.3e} s in {timing}, "
          f"{len(impacts)} impacts, first {impacts[:1]}, final {result.final}")
    assert result.dt == (case.dt if case.dt is not None else default_dt(case))
    assert result.steps == math.ceil(case.duration / result.dt - 1e-9)
    assert all(np.all(np.isfinite(column)) for column in result.trajectory.values())
    assert result.trajectory["t"][-1] == pytest.approx(result.steps * result.dt)
    assert len(result.final) == len(case.bodies)
    assert all(math.isfinite(v) for state in result.final for v in state.values())
    assert result.impacts, "every seed case has a contact"
    for impact in result.impacts:
        velocities = [impact["pre"]] + ([impact["post"]] if impact["post"] is not None else [])
        assert all(math.isfinite(v) for state in velocities for v in state.values())


@pytest.mark.slow
def test_a_long_yade_run_prints_edem_s_progress_lines(monkeypatch, capsys):
    """A YADE run prints edem's progress lines on stderr (not a TTY here) as the core does: simulated time,
    steps/s, body-steps/s, ETA, from the worker's reports every second (first line after 0.5 s here instead
    of 5 s); the worker's own report lines do not reach the user (nor the captured stderr an error's tail
    is cut from: ``test_a_child_s_stderr_is_relayed_line_by_line_as_it_comes``)."""
    monkeypatch.setattr(guards.Progress, "first", 0.5)
    monkeypatch.setattr(guards.Progress, "every", 0.5)
    case = dataclasses.replace(wall_drop(0.8), duration=1.5, output_interval=0.1)
    result = run_circle(case)
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.startswith("edem: t = ")]
    print(f"{result.parameters.get('steps')} steps; stderr: {err!r}")
    assert lines, err
    line_form = r"edem: t = \S+ of 1.5 s \(\d+%\), \S+ steps/s, \S+ body-steps/s, ETA \d+ s"
    assert all(re.fullmatch(line_form, line) for line in lines), lines
    assert "edem-progress" not in err
