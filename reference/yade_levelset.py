"""YADE as a true-shape reference engine: "yade-levelset:n", every body a z-invariant 2D level set (LS-DEM).

Each body is a ``LevelSet(twoD=True)`` on a regular grid of spacing h = b_min/n (n grid steps per semi-minor
axis, b_min the body's smaller half-size), its field the exact signed distance to the circle, ellipse or
rectangle (negative inside), computed here with numpy and passed to the worker in the JSON; its surface
nodes about one per grid step of perimeter. The 2D body's exact mass and inertia are imposed. An
axis-aligned wall is a ``utils.wall`` plane; any other is a fixed 2D level-set box (:func:`wall_box`) whose
face lies on the wall line and covers every point the bodies can reach. The contact law is the other YADE
adapters' (ViscElMat / Law2_ScGeom_ViscElPhys_Basic, kn, ks, cs = 0, friction), and each new contact's cn is
2ζ√(kn m_n) with m_n the core's contact effective mass (``damping_mass = "contact"``) or the translational
one (``"translational"``), set by the worker when the contact starts. docs/engines/yade-levelset.md maps
every field and gives the measured resolution error and cost.
"""

from __future__ import annotations

import math

import numpy as np

from edem import CIRCLE, ELLIPSE, RECTANGLE, EngineRefusal, RunResult, engine_label

from .engines import refuse_segments_and_sinks
from .yade_engine import (
    DEBIAN_PYTHON,
    DEFAULT_TIMEOUT,
    YADE_PY,
    material_dashpots,
    run_spec,
    wall_arguments,
    yade_spec,
)

DEFAULT_RESOLUTION = 40
"""Grid steps per semi-minor axis. Measured (docs/engines/yade-levelset.md): the seed first impacts lie within
0.42 % of v0 of n = 80 (1.3 % at n = 20), and a circle rolling at rest overlap mg/k ≈ 0.8 µm needs the
node polygon's sag h²/8r below it (n = 20: 3 µm, the contact chatters); a seed case costs 1.7–2.5 s."""
MARGIN = 2
"""Grid steps between the body's bounding box and the grid's edge, on every side."""
WALL_STEPS = 1000
"""Grid steps along an inclined wall's box (its grid step is also the box's half-thickness; see wall_box)."""
MAX_WALL_LENGTH = 1e9
"""Longest inclined-wall box, in smallest body half-sizes: the box's field rounds to about ε·length
(2.2e-16 × length), which stays below 1e-6 of every body's half-size up to 4.5e9 of them."""
BOX_NODES = 4
"""Surface nodes of a wall's box (unused in contacts: the bodies carry the nodes, see wall_box)."""
CONTACT_ANGLES = 360
"""Orientations over which :func:`contact_mass_scale` averages a body's contact on a flat face."""
BISECTIONS = 64
"""Bisection steps of the nearest-point root on an ellipse (the bracket shrinks to 2⁻⁶⁴ of its width)."""


def ellipse_distance(a: float, b: float, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Exact signed distance from the points (x, y) to the ellipse x²/a² + y²/b² = 1 (negative inside).

    Eberly's nearest-point root: in the first quadrant, with the larger semi-axis e0 along u, the nearest
    boundary point is (r0 u/(s + r0), v/(s + 1)) with r0 = (e0/e1)², s the root of
    (r0 z0/(s + r0))² + (z1/(s + 1))² = 1 (z = the point in semi-axis units), found by bisection on
    [z1 − 1, |(r0 z0, z1)| − 1] (0 as the upper end inside); points on the major axis in closed form."""
    swap = b > a
    e0, e1 = (b, a) if swap else (a, b)
    u, v = (np.abs(y), np.abs(x)) if swap else (np.abs(x), np.abs(y))
    z0, z1 = u / e0, v / e1
    g = z0 * z0 + z1 * z1 - 1.0
    r0 = (e0 / e1) ** 2
    lo = z1 - 1.0
    hi = np.where(g < 0.0, 0.0, np.hypot(r0 * z0, z1) - 1.0)
    on_axis = v == 0.0
    z1_safe = np.where(on_axis, 1.0, z1)  # the closed form below replaces these points
    for _ in range(BISECTIONS):
        s = 0.5 * (lo + hi)
        f = (r0 * z0 / (s + r0)) ** 2 + (z1_safe / (s + 1.0)) ** 2 - 1.0
        lo, hi = np.where(f > 0.0, s, lo), np.where(f > 0.0, hi, s)
    s = 0.5 * (lo + hi)
    dist = np.hypot(r0 * u / (s + r0) - u, v / (s + 1.0) - v)
    inner = u * e0 < e0 * e0 - e1 * e1  # on the major axis, inside the evolute: the nearest point is off it
    xde = np.where(inner, u * e0 / (e0 * e0 - e1 * e1), 1.0)
    axis = np.where(inner, np.hypot(e0 * xde - u, e1 * np.sqrt(np.maximum(0.0, 1.0 - xde * xde))),
                    np.abs(u - e0))
    return np.sign(g) * np.where(on_axis, axis, dist)


def signed_distance(code: int, a: float, b: float, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Signed distance (negative inside) from the points (x, y) of the body frame to the shape's boundary."""
    if code == CIRCLE:
        return np.hypot(x, y) - a
    if code == ELLIPSE:
        return ellipse_distance(a, b, x, y)
    qx, qy = np.abs(x) - a, np.abs(y) - b  # rectangle
    return np.hypot(np.maximum(qx, 0.0), np.maximum(qy, 0.0)) + np.minimum(np.maximum(qx, qy), 0.0)


def perimeter(code: int, a: float, b: float) -> float:
    if code == ELLIPSE:  # Ramanujan's second approximation (relative error below 1e-9 up to a/b = 5)
        q = ((a - b) / (a + b)) ** 2
        return math.pi * (a + b) * (1.0 + 3.0 * q / (10.0 + math.sqrt(4.0 - 3.0 * q)))
    return 2.0 * math.pi * a if code == CIRCLE else 4.0 * (a + b)


def surface_nodes(shape, n: int) -> int:
    """A body's surface nodes at n grid steps per semi-minor axis: about one per grid step of perimeter
    (what YADE's contact loop runs over, the run budget's count of the body)."""
    return math.ceil(perimeter(shape.code, shape.a, shape.b) / (min(shape.a, shape.b) / n))


def grid_points(shape, n: int) -> int:
    """The points of a body's grid at n grid steps per semi-minor axis (:func:`grid_field`), without building
    it: what the run budget bounds (each is a float in numpy, in the JSON and in YADE)."""
    nx, ny = _half_steps(shape.a, shape.b, min(shape.a, shape.b) / n)
    return (2 * nx + 1) * (2 * ny + 1) * 2


def level_set(body, n: int) -> dict:
    """The body's grid (two z layers one step apart), its signed-distance field and its surface-node count."""
    s = body.shape
    return grid_field(s.code, s.a, s.b, min(s.a, s.b) / n, surface_nodes(s, n))


def _half_steps(a: float, b: float, h: float) -> list[int]:
    """Grid steps from the centre to the grid's edge along x and y: the half-size plus MARGIN."""
    return [math.ceil(extent / h - 1e-9) + MARGIN for extent in (a, b)]


def grid_field(code: int, a: float, b: float, h: float, nodes: int) -> dict:
    """A grid of step h with the shape's centre at a grid point, covering it plus MARGIN steps on every side,
    two z layers one step apart (the field repeated), the shape's signed distance at every grid point."""
    half = _half_steps(a, b, h)
    x = h * np.arange(-half[0], half[0] + 1)
    y = h * np.arange(-half[1], half[1] + 1)
    field = signed_distance(code, a, b, x[:, None], y[None, :])
    return {"min": [-half[0] * h, -half[1] * h, -0.5 * h], "n": [len(x), len(y), 2], "spacing": h,
            "field": np.repeat(field[:, :, None], 2, axis=2).tolist(), "nodes": nodes}


def reach(case) -> float:
    """A bound on how far any body's centre moves in the case's duration T.

    The total energy (kinetic, spin included, plus gravity's potential) cannot grow: walls and contacts only
    store (≥ 0) or dissipate it. So ½ m_min v² ≤ E_k0 + g Σ m_j s_j, s_j ≤ ∫|v_j| dt the drop of body j, and
    every speed stays below U(t) = √(2 E_k0/m_min) + g (M/m_min) t (M the total mass): the reach is
    √(2 E_k0/m_min) T + ½ g (M/m_min) T²."""
    masses = [b.mass for b in case.bodies]
    m_min, t, g = min(masses), case.duration, math.hypot(*case.gravity)
    kinetic = sum(0.5 * b.mass * math.hypot(*b.velocity) ** 2 + 0.5 * b.inertia * b.spin**2
                  for b in case.bodies)
    return math.sqrt(2.0 * kinetic / m_min) * t + 0.5 * g * sum(masses) / m_min * t * t


def wall_box(k: int, wall, case) -> dict:
    """Wall k (not axis-aligned) as a fixed 2D level-set rectangle behind the wall line.

    Its face lies on the line and spans every body's centre projected on the line ± (its bounding radius +
    :func:`reach`), a half-length L. Its grid step H = max(largest bounding radius, 2L/WALL_STEPS) is also its
    half-thickness B, and its half-length is A = L + 2H: the signed distance is then the linear y − B on every
    grid cell from the box's middle line to MARGIN steps outside the face wherever the cell's grid points lie
    within A − B of the centre (the field is −min(B − |y|, A − |x|) inside), so over the covered span the
    grid's interpolation is exact for any overlap up to B. The nodes sit on the bodies: YADE's
    Ig2_LevelSet_LevelSet_ScGeom loops over the surface nodes of the body of smaller volume (area × grid
    step; the box's 4AB·H exceeds any body's) and takes the normal from that body's own field at its
    deepest node, the depth from the box's field. EngineRefusal when the face would exceed MAX_WALL_LENGTH
    smallest body half-sizes."""
    nx, ny = wall.normal
    tx, ty = ny, -nx  # the box's x axis; its y axis is the wall's normal
    px, py = wall.point
    d = reach(case)
    spans = [((b.position[0] - px) * tx + (b.position[1] - py) * ty, b.shape.bounding_radius + d)
             for b in case.bodies]
    lo, hi = min(u - r for u, r in spans), max(u + r for u, r in spans)
    half_length = 0.5 * (hi - lo)
    smallest = min(min(b.shape.a, b.shape.b) for b in case.bodies)
    if not half_length <= 0.5 * MAX_WALL_LENGTH * smallest:
        raise EngineRefusal(f"wall {k} (point {wall.point}, normal {wall.normal}): its level-set box would "
                            f"have to be {2.0 * half_length:.3g} m long to cover the bodies' reach "
                            f"({d:.3g} m in {case.duration:g} s), above {MAX_WALL_LENGTH:g} smallest "
                            f"half-sizes ({smallest:.3g} m), where its field rounds to 1e-6 of a body")
    h = max(max(b.shape.bounding_radius for b in case.bodies), 2.0 * half_length / WALL_STEPS)
    half_length += 2.0 * h
    mid = 0.5 * (lo + hi)
    return {"position": [px + mid * tx - h * nx, py + mid * ty - h * ny], "axis": None, "sense": None,
            "angle": math.atan2(ty, tx), "half_size": [half_length, h], "reach": d,
            "levelset": grid_field(RECTANGLE, half_length, h, h, BOX_NODES)}


def contact_mass_scale(case) -> float:
    """√(m_n/m) averaged over the bodies and CONTACT_ANGLES uniform orientations of each, m_n = 1/(1/m +
    (r×n)²/I) of the body resting on a flat face (n = y, r to its lowest point): the typical contact's
    dashpot relative to the translational one (1 for circles), for the materials' cn without the per-step
    hook. Between two bodies the same ratio holds for equal bodies; a bed's contacts are not at uniform
    orientations (flat-lying ellipses touch near their minor axis, ratio nearer 1), hence an expected
    difference of the dashpot."""
    theta = np.linspace(0.0, math.pi, CONTACT_ANGLES, endpoint=False)
    ratios = []
    for b in case.bodies:
        a2, b2 = b.shape.a ** 2, b.shape.b ** 2
        c, s = np.cos(theta), np.sin(theta)
        # lowest point: -A n / sqrt(n·A n) for n = y, A = R diag(a², b²) Rᵀ; its lever arm is its x
        lever = (a2 - b2) * s * c / np.sqrt(a2 * s * s + b2 * c * c)
        ratios.append(np.sqrt(1.0 / (1.0 + b.mass * lever * lever / b.inertia)))
    return float(np.mean(ratios))


def wall_spec(k: int, wall, case) -> dict:
    """A ``utils.wall`` for an axis-aligned wall, else the level-set box of :func:`wall_box`."""
    try:
        return wall_arguments(k, wall)
    except EngineRefusal:
        return wall_box(k, wall, case)


def run(case, resolution: int = DEFAULT_RESOLUTION, *, timeout: float = DEFAULT_TIMEOUT,
        python: str = DEBIAN_PYTHON, yade_py: str = YADE_PY, extra_engine: str | None = None) -> RunResult:
    """Run ``case`` in YADE, every body a 2D level set of ``resolution`` grid steps per semi-minor axis.

    ``timeout``, ``python``, ``yade_py`` and ``extra_engine`` as in
    :func:`edem_reference.yade_engine.run_yade`."""
    if resolution < 1:
        raise EngineRefusal(f"yade-levelset: the resolution must be a positive number of grid steps per "
                            f"semi-minor axis, got {resolution}")
    if case.contact.damping_mass == "stick-slip":
        raise EngineRefusal("yade-levelset: contact.damping_mass = \"stick-slip\" changes a contact's "
                            "dashpot with its stick/slip state at every step; YADE's cn is set once per "
                            "contact")
    refuse_segments_and_sinks("yade-levelset", case, "YADE has no facet–level-set contact "
                              "(Ig2_Facet_LevelSet); a segment would need a level-set box with rounded "
                              "ends and both faces")
    walls = [wall_spec(k, w, case) for k, w in enumerate(case.walls)]
    spec = yade_spec(case, walls, python, yade_py, extra_engine)
    spec.update(model="levelset", damping_mass=case.contact.damping_mass, own_mass=False)
    spec["bodies"] = [{"levelset": level_set(b, resolution), "mass": b.mass, "inertia": b.inertia,
                       "density": b.density, "position": list(b.position), "angle": b.angle,
                       "velocity": list(b.velocity), "spin": b.spin} for b in case.bodies]
    contact_mass = case.contact.damping_mass == "contact"
    materials = material_dashpots(case, spec, contact_mass_scale(case) if contact_mass else 1.0)
    if materials:
        cn = materials
    elif contact_mass:
        cn = ("2ζ√(kn m_n) from the contact's first step, m_n = 1/(1/m_i + 1/m_j + (r_i×n)²/I_i + "
              "(r_j×n)²/I_j) at YADE's contact point")
    else:
        cn = "2ζ√(kn m*), m* = the body's mass on a wall, m_i m_j/(m_i + m_j) between bodies"

    def described(out: dict) -> dict:
        return {
            "model": "every body a z-invariant 2D LevelSet (twoD=True) on a regular grid, h = min(a, b)/n, "
                     "its field the exact signed distance (negative inside), ⌈perimeter/h⌉ surface nodes "
                     "(nodesPath=2)",
            "resolution": resolution, "collider": "InsertionSortCollider(verletDist=0)",
            "contact_geometry": "Ig2_LevelSet_LevelSet_ScGeom (also with an inclined wall's fixed level-set "
                                "box), Ig2_Wall_LevelSet_ScGeom (node-based: the smaller body's deepest "
                                "surface node in the other's field; force at mid-overlap)",
            "contact_law": "ViscElMat, Ip2_ViscElMat_ViscElMat_ViscElPhys (frictAngle MatchMaker), "
                           "Law2_ScGeom_ViscElPhys_Basic; each new contact's cn set by the worker",
            "cn": cn, "damping_mass": case.contact.damping_mass,
            "wall_point": f"mid-overlap, ScGeom's contact point (the case asks {case.contact.wall_point!r})",
            "mass_source": "the 2D body's (m = ρ·area·1 m), imposed over the level set's own",
            "bodies": [{"body": k, "shape": b.shape.kind, "spacing": spec["bodies"][k]["levelset"]["spacing"],
                        "grid": spec["bodies"][k]["levelset"]["n"], **held}
                       for k, (b, held) in enumerate(zip(case.bodies, out["bodies"], strict=True))],
        }

    label = engine_label("yade-levelset", resolution)
    return run_spec(case, label, spec, described, python, yade_py, timeout)
