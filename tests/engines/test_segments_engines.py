"""Segment walls and sinks in the reference engines (pymunk, yade-circle, yade-clump) against the core and
closed forms; yade-levelset and analytic refuse them (exit status 4).

Each test prints its measurements before it asserts. The closed forms are written out here: a frictionless
disc sliding over a point leaves it where gravity's normal component no longer supplies the centripetal
force, cos θ = (v0²/(g r) + 2)/3, at speed v² = v0² + 2 g r (1 − cos θ); a disc hitting a point rebounds
with v' = v − (1 + e)(v·n) n, n from the point to the centre. YADE missing fails these tests as
EngineMissing (it is never skipped).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from edem import run_engine
from edem._case import case_from_dict
from edem._sinks import clear_of_walls
from edem.cli import main

R, DENSITY, G = 0.01, 2650.0, 9.81
REFERENCES = ["pymunk", "yade-circle"]


def disc_case(name, walls, bodies, duration, stiffness=1e7, gravity=(0.0, -G), **extra):
    return case_from_dict({"name": name, "duration": duration, "gravity": list(gravity),
                           "contact": {"stiffness": stiffness, "restitution": 0.8}, "walls": walls,
                           "bodies": bodies, **extra})


def disc(x, y, vx=0.0, vy=0.0, a=R):
    return {"shape": "circle", "a": a, "density": DENSITY, "position": [x, y], "velocity": [vx, vy]}


V0 = 0.1  # m/s: below √(g r) = 0.31 m/s, so the disc goes round the end before it leaves


def slide_off():
    """A disc resting on the segment y = 0, x ∈ [−0.05, 0.05], sliding (frictionless) off its end at V0."""
    return disc_case("slide_off", [{"start": [-0.05, 0.0], "end": [0.05, 0.0]}], [disc(0.045, R, V0)], 0.15,
                     output_interval=1e-3)


def test_disc_slides_off_the_end_of_a_segment():
    cos = (V0 * V0 / (G * R) + 2.0) / 3.0
    speed = math.sqrt(V0 * V0 + 2.0 * G * R * (1.0 - cos))
    rigid = (speed * cos, -speed * math.sqrt(1.0 - cos * cos))  # along the tangent at departure
    print(f"rigid theory: leaves the end at θ = {math.degrees(math.acos(cos)):.2f}°, v = ({rigid[0]:.5f}, "
          f"{rigid[1]:.5f}) m/s")
    case = slide_off()
    core = run_engine("edem", case)
    rows = {}
    for spec in ["edem", *REFERENCES]:
        result = core if spec == "edem" else run_engine(spec, case)
        last = [i for i in result.impacts if i["post"] is not None][-1]
        final = result.final[0]
        rows[spec] = (last["post"]["vx"], last["post"]["vy"], final["x"], final["y"])
        print(f"{spec}: {len(result.impacts)} impacts, the last ends at t = {last['t_end']:.5f} s "
              f"with v = ({last['post']['vx']:.5f}, {last['post']['vy']:.5f}); at t = {case.duration} s "
              f"x = {final['x']:.7f}, y = {final['y']:.7f} m; walls: {result.parameters.get('walls')}")
    for spec, (vx, vy, x, y) in rows.items():
        # the core's finite stiffness: the rest overlap mg/k = 8e-7 m is 1e-4 of r; the contact ends at
        # zero overlap, a step or two after zero force: measured 0.3 % of |v| in vy
        assert (vx, vy) == pytest.approx(rigid, abs=0.01 * speed), spec
        # the same trajectory: YADE has the core's law (measured 3e-9 m), pymunk rigid impulses and its
        # corner chatter (≈ 500 impacts, measured 1e-6 m)
        assert math.hypot(x - rows["edem"][2], y - rows["edem"][3]) < 1e-5, spec
    assert rows["edem"][3] < 0.0  # it went round the end and fell: an infinite line would have held it


def end_hit(stiffness):
    """A disc at 1 m/s along x hits the start point (0, 0) of the segment [0, 0.1] × {0}, half a radius
    above the line: no gravity."""
    return disc_case("end_hit", [{"start": [0.0, 0.0], "end": [0.1, 0.0]}], [disc(-0.02, 0.5 * R, 1.0)], 0.02,
                     stiffness=stiffness, gravity=(0.0, 0.0))


def test_disc_hits_a_segment_end_point():
    n = np.array([-math.sqrt(R * R - (0.5 * R) ** 2), 0.5 * R]) / R  # from the end point to the centre
    v = np.array([1.0, 0.0])
    rigid = v - 1.8 * (v @ n) * n
    print(f"rigid theory (e = 0.8, normal {n.round(4).tolist()}): v' = {rigid.round(5).tolist()}")
    measured = {}
    for stiffness in (1e7, 1e9):
        for spec in ["edem", *REFERENCES]:
            result = run_engine(spec, end_hit(stiffness))
            (impact,) = result.impacts
            post = np.array([impact["post"]["vx"], impact["post"]["vy"]])
            measured[spec, stiffness] = post
            print(f"k = {stiffness:.0e}, {spec}: one contact {impact['t_start']:.6f}–{impact['t_end']:.6f} "
                  f"s, v' = {post.round(5).tolist()}, off rigid theory by {np.linalg.norm(post - rigid):.5f}")
    # pymunk is rigid with Newton's restitution at its contact point: theory to rounding of its solver
    assert np.linalg.norm(measured["pymunk", 1e9] - rigid) < 1e-3
    # the penalty contact's normal turns while the centre moves during the contact (T_c ∝ k^(−1/2)):
    # 0.035 off at k = 1e7, about ten times less at 1e9, in the core and in YADE
    for spec in ("edem", "yade-circle"):
        soft, stiff = (np.linalg.norm(measured[spec, k] - rigid) for k in (1e7, 1e9))
        assert 0.02 < soft < 0.05 and stiff < soft / 5, spec
    # YADE's facet vertex against the core's rounded end, the same law: a first-order dt difference of the
    # integrators (measured 2e-4 at k = 1e7, 1.6e-3 at 1e9 at the default dt, 2.4e-4 at dt/4)
    for stiffness in (1e7, 1e9):
        assert np.linalg.norm(measured["yade-circle", stiffness] - measured["edem", stiffness]) < 5e-3


def spin_drop(wall_friction):
    """A disc spinning at 50 rad/s hits the middle of a segment inclined at 30° head-on at 1 m/s, no
    gravity; the contact law is frictionless, the segment's own friction ``wall_friction`` (None: none)."""
    th = math.radians(30.0)
    n, half = (-math.sin(th), math.cos(th)), 0.05
    wall = {"start": [-half * math.cos(th), -half * math.sin(th)], "end": [half * math.cos(th),
                                                                          half * math.sin(th)]}
    if wall_friction is not None:
        wall["friction"] = wall_friction
    body = disc(n[0] * (R + 0.002), n[1] * (R + 0.002), -n[0], -n[1])
    body["spin"] = 50.0
    return disc_case("spin_drop", [wall], [body], 0.006, gravity=(0.0, 0.0))


def test_a_segment_friction_override_acts_on_an_inclined_segment():
    omega = {}
    for wall_friction in (None, 0.5):
        for spec in ["edem", *REFERENCES]:
            result = run_engine(spec, spin_drop(wall_friction))
            (impact,) = result.impacts
            omega[spec, wall_friction] = impact["post"]["omega"]
            print(f"segment friction {wall_friction}, {spec}: v⁺ = ({impact['post']['vx']:.5f}, "
                  f"{impact['post']['vy']:.5f}), ω⁺ = {impact['post']['omega']:.4f} rad/s")
    for spec in ["edem", *REFERENCES]:
        assert omega[spec, None] == pytest.approx(50.0, abs=1e-9)  # the frictionless law: no torque
    # μ_w = 0.5 sticks (the rigid friction impulse μ(1 + e)m v0 would change the slip by 2.7 m/s against
    # ω r = 0.5 m/s): a rigid disc rolls away with ω r = v_t, ω⁺ = ω/3 (I = m r²/2)
    assert omega["pymunk", 0.5] == pytest.approx(50.0 / 3.0, rel=1e-6)
    # the core's and YADE's tangential spring overshoot rolling (−19 % measured, docs/engines.md); YADE's
    # mid-overlap lever arm and first shear step differ from the core's by up to 2.7 % and 1.3 %
    assert omega["yade-circle", 0.5] == pytest.approx(omega["edem", 0.5], rel=0.04)
    assert omega["edem", 0.5] < 0.9 * 50.0 / 3.0


SLOT = 0.025  # half-width of the slot between the two floor segments: two bodies abreast pass
SINK = [-0.1, -0.3, 0.1, -0.05]
REINSERT = [-0.05, 0.06, 0.05, 0.14]
DT = 5e-5


def slot_case(reinsert=True, duration=0.6):
    """Four bodies (two circles, two ellipses) fall through the slot of a frictionless hopper of two
    segments into a sink below; reinserted above the hopper (or not)."""
    walls = [{"start": [-0.1, 0.05], "end": [-SLOT, 0.0]}, {"start": [SLOT, 0.0], "end": [0.1, 0.05]}]
    bodies = [disc(0.0, 0.03), disc(-0.018, 0.06), disc(0.02, 0.09), disc(-0.03, 0.12)]
    for body in bodies[2:]:
        body.update(shape="ellipse", a=0.012, b=0.0075, angle=20.0)
    sink = {"region": SINK}
    if reinsert:
        sink["reinsert_region"] = REINSERT
    return disc_case("slot", walls, bodies, duration, stiffness=1e6, sinks=[sink], dt=DT, output_interval=DT)


def inside(pos, region):
    x0, y0, x1, y1 = region
    return (pos[..., 0] >= x0) & (pos[..., 0] <= x1) & (pos[..., 1] >= y0) & (pos[..., 1] <= y1)


@pytest.mark.parametrize("spec", ["pymunk", "yade-circle", "yade-clump"])
def test_sink_with_reinsertion_records_every_exit_and_reinserts_at_rest(spec):
    case = slot_case()
    result = run_engine(spec, case)
    core = run_engine("edem", case)
    traj = result.trajectory
    steps = np.rint(traj["t"] / DT).astype(int)
    n = len(case.bodies)
    pos = np.stack([traj["x"], traj["y"]], axis=-1).reshape(-1, n, 2)
    vel = np.stack([traj["vx"], traj["vy"], traj["omega"]], axis=-1).reshape(-1, n, 3)
    step = steps.reshape(-1, n)[:, 0]
    assert np.array_equal(step, np.arange(len(step)))  # a sample every step
    rows = result.outflow
    print(f"{spec}: {len(rows)} exits (the core: {len(core.outflow)}): {rows.round(5).tolist()}")
    # body 0 falls through the middle of the slot touching nothing: its first exit is the first step
    # whose end finds its centre below the sink's top (the integrators differ by up to a step)
    free_fall = math.sqrt(2.0 * (case.bodies[0].position[1] - SINK[3]) / G)
    first, first_core = (next(t for t, b, _ in out if b == 0) for out in (rows, core.outflow))
    print(f"body 0's first exit at {first:.5f} s, the core's {first_core:.5f} s, free fall {free_fall:.5f} s")
    assert len(rows) >= 6  # the hopper returns every body to the slot: each leaves once, most again
    jumps = np.argwhere(np.linalg.norm(np.diff(pos, axis=0), axis=-1) > 0.05)  # (sample before, body)
    assert sorted((int(i) + 1, int(k)) for i, k in jumps) == sorted(
        (round(t / DT), int(b)) for t, b, _ in rows), "every exit is a reinsertion and every jump an exit"
    assert not inside(pos, SINK).any()  # put back in the step it entered: never sampled inside
    for t, b, mass in rows:
        i, k = round(t / DT), int(b)
        assert mass == pytest.approx(case.bodies[k].mass, rel=1e-12)
        before = pos[i - 1, k] + vel[i - 1, k, :2] * DT  # where the step took it (up to g dt²)
        assert before[1] < SINK[3] + G * DT * DT and pos[i - 1, k, 1] > SINK[3]
        assert inside(pos[i, k], REINSERT) and np.all(vel[i, k] == 0.0)
        if i + 1 < len(step):  # the next step's forces, from this place: gravity alone, so no overlap
            # (later steps may see a contact: a body falling onto the one just placed at rest below it)
            assert vel[i + 1, k] == pytest.approx([0.0, -G * DT, 0.0], rel=1e-9, abs=1e-15)
        if case.bodies[k].shape.kind == "circle":
            others = [j for j in range(n) if j != k]
            gaps = [np.linalg.norm(pos[i, k] - pos[i, j]) - R - case.bodies[j].shape.bounding_radius
                    for j in others]
            assert min(gaps) > 0.0 and clear_of_walls(case, pos[i:i + 1, k], R)[0]
    assert abs(first - free_fall) <= 2 * DT and abs(first - first_core) <= 2 * DT
    assert "sink_rule" in result.parameters and result.parameters["sinks"][0]["region"] == SINK


@pytest.mark.parametrize("spec", ["pymunk", "yade-circle"])
def test_sink_without_reinsertion_leaves_the_body_at_rest_where_it_left(spec):
    case = slot_case(reinsert=False, duration=0.3)
    result, core = run_engine(spec, case), run_engine("edem", case)
    print(f"{spec}: exits {result.outflow.round(5).tolist()}; the core's {core.outflow.round(5).tolist()}")
    print(f"final {result.final}")
    traj, n = result.trajectory, len(case.bodies)
    pos = np.stack([traj["x"], traj["y"]], axis=-1).reshape(-1, n, 2)
    assert len(result.outflow) >= 2 and result.outflow[0][1] == core.outflow[0][1] == 0
    assert result.outflow[0][0] == pytest.approx(core.outflow[0][0], abs=2 * DT)  # body 0's straight fall
    for t, b, _ in result.outflow:
        i, k, final = round(t / DT), int(b), result.final[int(b)]
        assert inside(np.array([final["x"], final["y"]]), SINK)
        assert final["vx"] == final["vy"] == final["omega"] == 0.0
        assert np.all(pos[i:, k] == pos[i, k]) and pos[i - 1, k, 1] > SINK[3]  # parked where it left
    gone = set(result.outflow[:, 1].astype(int).tolist())
    assert all(not inside(np.array([f["x"], f["y"]]), SINK) for f in result.final if f["body"] not in gone)


@pytest.mark.parametrize("engine", ["analytic", "yade-levelset"])
@pytest.mark.parametrize("what", ["segment", "sink"])
def test_engines_without_segments_or_sinks_refuse_them(engine, what, tmp_path, capsys):
    walls = ('[[walls]]\nstart = [-0.1, 0.0]\nend = [0.1, 0.0]\n' if what == "segment"
             else '[[walls]]\npoint = [0.0, 0.0]\nnormal = [0.0, 1.0]\n'
                  '[[sinks]]\nregion = [-0.1, -0.3, 0.1, -0.05]\n')
    path = tmp_path / "case.toml"
    path.write_text(f'duration = 0.05\n[contact]\nstiffness = 1e7\nrestitution = 0.8\n{walls}'
                    '[[bodies]]\nshape = "circle"\na = 0.01\ndensity = 2650.0\nposition = [0.0, 0.02]\n')
    status = main(["run", str(path), "--engine", engine, "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    print(status, err)
    assert status == 4
    assert f"{engine}: " in err and ("is a segment" if what == "segment" else "sink") in err
    assert not (tmp_path / "out").exists()
