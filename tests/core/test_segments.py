"""Finite walls (segments) and sinks in the core: the contact geometry against a
finely sampled boundary, a disc leaving a segment's rounded end against the closed form of a particle on a
circle, a segment inside its ends against an infinite wall, sinks against free fall, and the case errors."""

import math

import numpy as np
import pytest

from edem._case import case_from_dict
from edem._compiled import run_compiled
from edem._errors import CaseError
from edem._geometry import wall_geometry
from edem._output import write_run
from edem._shapes import CIRCLE, ELLIPSE, RECTANGLE
from tests.conftest import ROOT

A, B = np.array([0.0, 0.0]), np.array([0.1, 0.0])


def boundary(code, a, b, centre, angle, m=200_000):
    """m points of the body's boundary (global)."""
    t = np.linspace(0.0, 2.0 * math.pi, m, endpoint=False)
    if code == RECTANGLE:
        u = np.stack([np.clip(1.5 * np.cos(t), -1, 1) * a, np.clip(1.5 * np.sin(t), -1, 1) * b], 1)
    else:
        u = np.stack([a * np.cos(t), b * np.sin(t)], 1)
    c, s = math.cos(angle), math.sin(angle)
    return centre + u @ np.array([[c, s], [-s, c]])


def inside(code, a, b, centre, angle, p):
    c, s = math.cos(angle), math.sin(angle)
    lx, ly = (p - centre) @ np.array([c, s]), (p - centre) @ np.array([-s, c])
    return max(abs(lx) / a, abs(ly) / b) < 1 if code == RECTANGLE else (lx / a) ** 2 + (ly / b) ** 2 < 1


def brute(code, a, b, centre, angle):
    """The expected contacts with segment AB, from the sampled boundary: each face point beyond the line
    (on the side away from the centre) that projects within AB, deepest first (a rectangle: its corners);
    else each end point inside the body, at its nearest boundary point."""
    pts = boundary(code, a, b, centre, angle)
    u = (B - A) / np.linalg.norm(B - A)
    n = np.array([-u[1], u[0]])
    if (centre - A) @ n < 0:
        n = -n
    depth = -(pts - A) @ n
    along = (pts - A) @ u
    k = np.argmax(depth)
    if depth[k] > 0 and 0 <= along[k] <= np.linalg.norm(B - A):
        return [(depth[k], pts[k], -n)]
    out = []
    for e in (A, B):
        if (along[k] < 0) != (e is A) or not inside(code, a, b, centre, angle, e):
            continue
        d = np.hypot(*(pts - e).T)
        q = pts[np.argmin(d)]
        out.append((d.min(), q, (q - e) / d.min()))
    return out


@pytest.mark.parametrize("code, a, b, centre, angle", [
    (ELLIPSE, 0.02, 0.01, (0.05, 0.009), 0.3),        # the face
    (ELLIPSE, 0.02, 0.01, (0.05, -0.008), 2.0),       # the other face
    (ELLIPSE, 0.02, 0.01, (0.108, 0.004), 0.7),       # end B inside, the deepest point beyond it
    (ELLIPSE, 0.02, 0.01, (-0.012, 0.003), -0.4),     # end A
    (CIRCLE, 0.01, 0.01, (0.105, 0.006), 0.0),        # a circle over end B
    (ELLIPSE, 0.03, 0.006, (0.11, -0.001), 0.15),     # a thin ellipse across end B
])
def test_segment_contact_matches_the_sampled_boundary(code, a, b, centre, angle):
    centre = np.array(centre)
    got = wall_geometry(code, a, b, centre, angle, A, (0.0, 1.0), B)
    want = brute(code, a, b, centre, angle)
    print(f"{code=} {centre=} {angle=}: got {[(g.depth, g.point.tolist(), g.normal.tolist()) for g in got]}; "
          f"sampled {[(d, p.tolist(), m.tolist()) for d, p, m in want]}")
    assert len(got) == len(want) == 1
    (depth, point, normal), g = want[0], got[0]
    scale = 2 * math.pi * max(a, b) / 200_000  # the sampling's spacing
    assert g.depth == pytest.approx(depth, abs=scale) and np.allclose(g.point, point, atol=5 * scale)
    assert np.allclose(g.normal, normal, atol=1e-3)


def test_a_rectangle_on_a_segment_end_touches_through_its_corner_and_the_end():
    """A rectangle lying on the segment over end B: its corner within the segment on the face, end B
    through the rectangle's bottom side (depth its distance to that side)."""
    got = wall_geometry(RECTANGLE, 0.02, 0.005, (0.11, 0.0049), 0.0, A, (0.0, 1.0), B)
    print([(g.feature, g.depth, g.point.tolist(), g.normal.tolist()) for g in got])
    assert sorted(g.feature for g in got) == [2, 5]  # corner 2 (−a, −b) at x = 0.09; corner 3 is beyond B
    corner, end = sorted(got, key=lambda g: g.feature)
    assert corner.depth == pytest.approx(1e-4) and np.allclose(corner.normal, [0, -1])
    assert end.depth == pytest.approx(1e-4) and np.allclose(end.normal, [0, -1])
    assert np.allclose(end.point, [0.1, -1e-4])


def test_face_and_end_meet_continuously():
    """An ellipse slid along the segment past end B at a fixed height and tilt: one contact at every
    position, its depth and normal continuous where the face hands over to the end."""
    xs = np.linspace(0.09, 0.118, 561)
    depths, normals, kinds = [], [], []
    for x in xs:
        (g,) = wall_geometry(ELLIPSE, 0.02, 0.01, (x, 0.0085), 0.4, A, (0.0, 1.0), B)
        depths.append(g.depth), normals.append(g.normal), kinds.append(g.feature)
    depths, normals = np.array(depths), np.array(normals)
    switch = int(np.flatnonzero(np.diff(kinds))[0])
    print(f"face → end at x = {xs[switch]:.5f}: depth {depths[switch - 1:switch + 3]}, normal "
          f"{normals[switch - 1:switch + 3].tolist()}")
    steps = np.abs(np.diff(depths)), np.abs(np.diff(normals, axis=0)).max(axis=1)
    assert set(kinds) == {0, 5}
    for step in steps:  # the hand-over's step no larger than its neighbours' (the slope's)
        assert step[switch] <= 1.1 * max(step[switch - 1], step[switch + 1]) + 1e-12


def _case(walls, bodies, **top):
    data = {"name": "seg", "duration": 0.05, "gravity": [0.0, -9.81],
            "contact": {"stiffness": 1e7, "restitution": 0.5}, "walls": walls, "bodies": bodies}
    data.update(top)
    return case_from_dict(data, ROOT / "seg.toml")


DISC = {"shape": "circle", "a": 0.005, "density": 1000.0}


def test_a_segment_acts_as_an_infinite_wall_between_its_ends():
    """A disc dropped on the middle of a long segment: the trajectory of the same disc on the infinite
    wall through it, to rounding."""
    body = dict(DISC, position=[0.0, 0.006], angle=0.0, velocity=[0.1, -0.5], spin=3.0)
    seg = run_compiled(_case([{"start": [-1.0, 0.0], "end": [1.0, 0.0], "friction": 0.4}], [body]))
    wall = run_compiled(_case([{"point": [0.0, 0.0], "normal": [0.0, 1.0], "friction": 0.4}], [body]))
    diff = max(np.abs(seg.trajectory[k] - wall.trajectory[k]).max() for k in ("x", "y", "vx", "vy", "omega"))
    print(f"largest difference segment − infinite wall: {diff:.3g}; {len(seg.impacts)} impacts")
    assert len(seg.impacts) == len(wall.impacts) >= 1 and diff < 1e-12


@pytest.mark.parametrize("v0", [0.02, 0.1])
def test_a_disc_leaves_a_rounded_end_where_a_particle_leaves_a_circle(v0):
    """A frictionless disc sliding off a segment's end pivots on the end point and leaves it where the
    contact force vanishes: for a point mass on a circle of radius r (the disc's centre about the end),
    cos θ = 2/3 + v0²/(3 g r) (no rotation without friction). Measured +0.21° at both speeds: the impact ends
    when the depth reaches zero, a little after the clipped force has vanished (the dashpot holds while the
    disc separates); the overlap (m g/k ≈ 2e-5 r) and dt = T_c/50 move it by far less. Tolerance 0.5°."""
    r, g = 0.005, 9.81
    disc = dict(DISC, position=[0.0995 - 1e-3, r - 7.7e-8], angle=0.0, velocity=[v0, 0.0])  # m g/k deep
    case = _case([{"start": [0.0, 0.0], "end": [0.1, 0.0]}], [disc], duration=0.2,
                 contact={"stiffness": 1e7, "restitution": 0.5, "friction": 0.0})
    result = run_compiled(case)
    end = next(e for e in result.impacts if e["t_end"] is not None and e["t_end"] > 0.0)
    tr = result.trajectory
    k = int(np.searchsorted(tr["t"], end["t_end"]))
    x, y = tr["x"][k] - 0.1, tr["y"][k]
    theta = math.degrees(math.atan2(x, y))
    want = math.degrees(math.acos(2.0 / 3.0 + v0 ** 2 / (3.0 * g * r)))
    print(f"v0 = {v0} m/s: contact ends at t = {end['t_end']:.5f} s, centre at {theta:.2f}° from the "
          f"vertical through the end; particle on a circle {want:.2f}°")
    assert abs(theta - want) < 0.5


def test_a_sink_with_reinsertion_repeats_the_free_fall():
    """Two discs falling from rest 0.1 m above a sink (no walls): each exit is recorded when its centre
    reaches the region, after the free-fall time √(2h/g) to one step; reinserted at rest in its region, each
    falls again with the same period; exits and reinsertions stay clear of each other."""
    bodies = [dict(DISC, position=[x, 0.1], angle=0.0) for x in (0.0, 0.05)]
    case = _case([], bodies, duration=0.5, output_interval=1e-3,
                 sinks=[{"region": [-1.0, -1.0, 1.0, 0.0], "reinsert_region": [-0.02, 0.1, 0.07, 0.1001]}])
    result = run_compiled(case)
    rows = result.outflow
    fall = math.sqrt(2 * 0.1 / 9.81)
    print(f"free fall {fall:.5f} s, dt {result.dt:.3g} s; outflow rows {rows.tolist()}")
    assert rows.shape == (2 * int(0.5 / fall), 3)
    assert np.allclose(rows[:2, 0], fall, atol=2 * result.dt) and sorted(rows[:2, 1]) == [0, 1]
    assert np.allclose(rows[:, 2], 1000.0 * math.pi * 0.005 ** 2)
    per_body = [np.diff(rows[rows[:, 1] == i, 0]) for i in (0, 1)]
    band = math.sqrt(2 * 0.1001 / 9.81) - fall  # where in the 0.1 mm high band it was put back
    assert all(np.allclose(p, fall, atol=band + 3 * result.dt) for p in per_body)


def test_a_sink_without_reinsertion_takes_the_body_out_and_writes_the_outflow(tmp_path):
    """A disc through a slot between two segments into a sink: it leaves the run at rest where it left
    (no contact, no motion), its exit in outflow.csv; the disc resting on the floor beside it is unmoved."""
    walls = [{"start": [-0.1, 0.0], "end": [-0.007, 0.0]}, {"start": [0.007, 0.0], "end": [0.1, 0.0]}]
    bodies = [dict(DISC, position=[0.0, 0.02], angle=0.0),
              dict(DISC, position=[0.05, 0.005 - 5e-6], angle=0.0)]
    case = _case(walls, bodies, duration=0.3, sinks=[{"region": [-0.1, -0.2, 0.1, -0.05]}])
    result = run_compiled(case)
    tr = result.trajectory
    last = tr["t"] == tr["t"].max()
    print(f"outflow {result.outflow.tolist()}; final {tr['y'][last].tolist()}")
    assert result.outflow.shape == (1, 3) and result.outflow[0, 1] == 0
    assert -0.06 < tr["y"][last & (tr["body"] == 0)][0] < -0.05 and tr["vy"][last & (tr["body"] == 0)][0] == 0
    assert abs(tr["y"][last & (tr["body"] == 1)][0] - (0.005 - 5e-6)) < 1e-4
    write_run(result, tmp_path / "out")
    assert (tmp_path / "out" / "outflow.csv").read_text().splitlines()[0] == "t,body,mass"


@pytest.mark.parametrize("wall, sinks, field, problem", [
    ({"start": [0.0, 0.0], "end": [0.0, 0.0]}, [], "walls[0].end", "zero length"),
    ({"start": [0.0, 0.0], "end": [1.0, 0.0], "normal": [0.0, 1.0]}, [], "walls[0].normal", "not both"),
    ({"start": [0.0, float("nan")], "end": [1.0, 0.0]}, [], "walls[0].start", "finite"),
    ({"point": [0.0, 0.0], "normal": [0.0, 1.0]}, [{"region": [1.0, 0.0, 0.0, 1.0]}], "sinks[0].region",
     "xmin < xmax"),
    ({"point": [0.0, 0.0], "normal": [0.0, 1.0]}, [{"region": [0.0, 0.0, 1.0, 1.0],
                                                     "reinsert_region": [0.5, 0.5, 2.0, 2.0]}],
     "sinks[0].reinsert_region", "meets the sink"),
    ({"point": [0.0, 0.0], "normal": [0.0, 1.0]}, [{"region": [0.0, 5.0, 1.0, 6.0],
                                                     "reinsert_region": [0.0, -1.0, 1.0, 0.001]}],
     "sinks[0].reinsert_region", "no place"),
])
def test_bad_walls_and_sinks_name_the_field(wall, sinks, field, problem):
    with pytest.raises(CaseError) as err:
        _case([wall], [dict(DISC, position=[0.0, 0.5], angle=0.0)], sinks=sinks)
    print(err.value)
    assert field in str(err.value) and problem in str(err.value)
