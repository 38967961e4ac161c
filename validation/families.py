"""Derived cases, convergence families, the tilt sweep and the seed's claims.

Derived cases come from a seed case in code (dataclasses.replace): shortened to the first impact, re-tilted,
with another time step, stiffness, k_t/k_n or restitution; a derived case's name is the seed's with ``@``
and what changed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from edem.restitution import clipped_duration, clipped_restitution, damping_ratio
from edem.shapes import Shape, support_point
from edem.timestep import contact_time

FIRST_IMPACT_GAP = 0.01
"""Gap left between the body and the wall at the start of a first-impact case, as a fraction of its b."""
FIRST_IMPACT_SLACK = 0.5
"""How much further (as a fraction of b) the body may fall in an engine whose shape lies inside the ellipse
(an inscribed polygon or clump) before it touches."""
FIRST_IMPACT_SPAN = 3.0
"""A first-impact case then runs this many of its longest normal contact times π√(m/k)."""
FIRST_IMPACT_SAMPLES = 300
"""Trajectory samples of a first-impact case."""


def _wall_frame(case):
    """The first wall's point and normal, and gravity's component along it (gravity must be normal to it)."""
    wall = case.walls[0]
    n = np.asarray(wall.normal, dtype=float)
    g = np.asarray(case.gravity, dtype=float)
    g_n = float(g @ n)
    if np.hypot(*(g - g_n * n)) > 1e-12 * max(1.0, abs(g_n)):
        raise ValueError(f"case {case.name}: gravity is not normal to wall 0")
    return np.asarray(wall.point, dtype=float), n, g_n


def height(case) -> float:
    """Distance (m) from wall 0 to body 0 along the wall's normal."""
    point, n, _ = _wall_frame(case)
    body = case.bodies[0]
    return float((np.asarray(body.position) - point) @ n) - body.shape.support(body.angle, -n)


def first_impact(case, name: str | None = None):
    """``case`` started just before body 0 meets wall 0 with the speed it would have reached, and stopped
    a few contact times after: the same first impact at a fraction of the cost."""
    _, n, g_n = _wall_frame(case)
    body = case.bodies[0]
    fall = height(case)
    gap = min(fall, FIRST_IMPACT_GAP * min(body.shape.a, body.shape.b))
    v = np.asarray(body.velocity, dtype=float)
    v_n = -math.sqrt((v @ n) ** 2 + 2.0 * abs(g_n) * (fall - gap))
    moved = replace(body, position=tuple(np.asarray(body.position) - (fall - gap) * n),
                    velocity=tuple(v - (v @ n) * n + v_n * n))
    flight = (gap + FIRST_IMPACT_SLACK * min(body.shape.a, body.shape.b)) / abs(v_n)
    duration = flight + FIRST_IMPACT_SPAN * math.pi * math.sqrt(body.mass / case.contact.stiffness)
    return replace(case, name=name or f"{case.name}@first", bodies=(moved, *case.bodies[1:]),
                   duration=duration, output_interval=duration / FIRST_IMPACT_SAMPLES)


def tilted(case, degrees: float):
    """The first-impact case of body 0 turned to ``degrees``, its lowest point as high above wall 0."""
    _, n, _ = _wall_frame(case)
    body = case.bodies[0]
    angle = math.radians(degrees)
    lift = body.shape.support(angle, -n) - body.shape.support(body.angle, -n)
    turned = replace(body, angle=angle, position=tuple(np.asarray(body.position) + lift * n))
    return first_impact(replace(case, bodies=(turned, *case.bodies[1:])), f"{case.name}@tilt{degrees:g}")


def with_dt(case, steps_per_contact: float):
    """``case`` with dt = T_c / steps_per_contact (T_c: edem.timestep.contact_time)."""
    dt = contact_time(case) / steps_per_contact
    return replace(case, name=f"{case.name}@dt{steps_per_contact:g}", dt=dt,
                   output_interval=max(case.output_interval, dt))  # (sampling every step, without a note)


def with_stiffness(case, stiffness: float):
    """``case`` with normal stiffness ``stiffness`` (N/m per m), k_t/k_n kept, dt left to follow it."""
    return replace(case, name=f"{case.name}@k{stiffness:.0e}",
                   contact=replace(case.contact, stiffness=stiffness))


def with_kt_ratio(case, ratio: float):
    """``case`` with k_t/k_n = ``ratio`` (the tangential spring; dt left to follow it)."""
    return replace(case, name=f"{case.name}@kt{ratio:g}",
                   contact=replace(case.contact, tangential_stiffness_ratio=ratio))


def translational_dashpot_restitution(case, analytic) -> float:
    """The restitution e' of the first impact's contact when its dashpot c = 2ζ√(k m) is sized with the
    translational mass m (a wall: the body's; two bodies: their reduced mass), as YADE does, instead of the
    contact's normal effective mass m_n = 1/M: ζ' = ζ√(m M), e' = clipped_restitution(ζ') (notes: a/b = 2,
    tilt 30°: 0.8 → 0.746). M comes from the contact of ``analytic`` (the analytic engine's result)."""
    detail = analytic.parameters["first_impact"]
    if "mobility" in detail:
        mobility = detail["mobility"]
        m = 1.0 / sum(1.0 / b.mass for b in case.bodies)
    else:
        body = case.bodies[detail["body"]]
        n = np.asarray(detail["normal"])
        angle = body.angle + body.spin * detail["t"]
        r = support_point(body.shape.code, body.shape.a, body.shape.b, angle, -n)
        mobility = 1.0 / body.mass + float(r[0] * n[1] - r[1] * n[0]) ** 2 / body.inertia
        m = body.mass
    return clipped_restitution(damping_ratio(case.contact.restitution) * math.sqrt(m * mobility))


def equal_area_circles(case):
    """``case`` with every body its circle of equal area (radius √(area/π): mass kept, inertia m r²/2), the
    shape-blind model of ``yade-circle``."""
    circles = tuple(replace(b, shape=Shape("circle", r, r))
                    for b in case.bodies for r in [math.sqrt(b.shape.area / math.pi)])
    return replace(case, name=f"{case.name}@circles", bodies=circles)


def with_restitution(case, restitution: float):
    """``case`` with the contact restitution ``restitution``."""
    return replace(case, name=f"{case.name}@e{restitution:.4f}",
                   contact=replace(case.contact, restitution=restitution))


# --- convergence families -------------------------------------------------------------------------------

FAMILY_CASE = "drop_ar20_mu00"
"""The seed case most families refine, shortened to its first impact (a/b = 2, tilt 30°, frictionless)."""


@dataclass(frozen=True)
class Family:
    """One resolution knob turned over ``values``. ``prepare(seed)`` is the family's first-impact case,
    ``member(base, value)`` the (engine spec, case) of one run and ``spacing(value)`` its resolution h
    (smaller is finer). The error of ``metric`` against ``reference`` ("analytic" or "analytic-translational"
    on the base case, or "finest": the member at ``reference_value``) is fitted as C·h^p; the check asks
    the finest run to beat the coarsest and, unless ``min_order`` is None (a convergence known not to be
    monotone), p ≥ ``min_order``. ``case`` is the seed case refined, ``groups`` the metric groups measured
    (the first impact's, or ``("collide",)``)."""

    name: str
    title: str
    engine: str
    parameter: str
    values: tuple
    prepare: object
    member: object
    spacing: object
    spacing_label: str
    metric: str
    expected_order: float
    min_order: float | None
    reference: str
    reason: str
    reference_value: float | None = None
    case: str = FAMILY_CASE
    groups: tuple = ("impact",)
    placed: bool = False
    """Whether each member runs in every :func:`placements` and its error is the worst of them."""

    def jobs(self, seed) -> tuple[object, list[tuple[object, str, object]]]:
        """The base case, and (value, engine spec, case) of every member (the "finest" reference last)."""
        base = self.prepare(seed)
        values = self.values + ((self.reference_value,) if self.reference == "finest" else ())
        return base, [(v, *self.member(base, v)) for v in values]

    def placements(self, case) -> list:
        """A member's cases: itself first, then (if ``placed``) its other placements on the step grid."""
        return placements(case) if self.placed else [case]


PLACEMENT_STARTS = (0.0, 0.25, 0.5, 0.75)
"""Where in a step a placed member's contact starts: its body moved back along its approach by these
fractions of a step's travel."""
PLACEMENT_LENGTHS = (0.0, 0.25, 0.5, 0.75)
"""How a placed member's contact falls on the steps: its dt shortened so that the contact lasts these
fractions of a step longer."""


def placements(case) -> list:
    """``case`` and its 15 other placements on the step grid (:data:`PLACEMENT_STARTS` ×
    :data:`PLACEMENT_LENGTHS`). A contact that starts and ends within a step carries an error at each end
    that depends on where in its step that end falls; for a damped contact each is O(dt²), and they cancel
    when the contact lasts a whole number of steps and add when it lasts a half more. One run per dt samples
    that at a phase that drifts with dt (an order fitted to it is erratic: 1.09 for the tilted ellipse, whose
    worst error over the placements falls as dt^2.00, ``tests/test_timestep.py``); the worst over the 16 is
    the error bound at that dt. Body 0 approaches wall 0 along its normal at the case's speed."""
    _, n, _ = _wall_frame(case)
    body = case.bodies[0]
    speed = abs(float(np.asarray(body.velocity, dtype=float) @ n))
    lasts = _contact_duration(case)
    out = []
    for length in PLACEMENT_LENGTHS:
        dt = case.dt / (1.0 + length * case.dt / lasts)
        for start in PLACEMENT_STARTS:
            if (length, start) == (0.0, 0.0):
                out.append(case)
                continue
            moved = replace(body, position=tuple(np.asarray(body.position) + start * speed * dt * n))
            out.append(replace(case, name=f"{case.name}@place{length:g},{start:g}", dt=dt,
                               bodies=(moved, *case.bodies[1:]), duration=case.duration + dt))
    return out


def _contact_duration(case) -> float:
    """The force-clipped contact time (s) of body 0 on a wall at the case's e, sized with its mass (the
    placements need it only to spread a contact's length over a step)."""
    omega = math.sqrt(case.contact.stiffness / case.bodies[0].mass)
    return clipped_duration(damping_ratio(case.contact.restitution), omega)


def _stiffer(base, k: float):
    return first_impact(with_dt(with_stiffness(base, k), 500), f"{base.name}@k{k:.0e}")


CLUMP_STIFFNESS = 1e9
"""k_n of the clump family: its overlap (~0.04 mm) stays below the rise between neighbouring spheres."""


def _dt_family(name: str, pose: str, prepare, reason: str) -> Family:
    """The core's time-step family on the first impact ``prepare(seed)``: dt = T_c/s for s = 10 … 200 against
    the run at T_c/2000, gravity off, each member's error the worst over its 16 :func:`placements`."""
    return Family(name, f"the core: time step dt = T_c/s ({pose})", "edem", "T_c/dt", (10, 20, 50, 100, 200),
                  lambda seed: replace(prepare(seed), gravity=(0.0, 0.0)),
                  lambda base, s: ("edem", with_dt(base, s)), lambda s: 1.0 / s, "dt/T_c",
                  "impact1_restitution", 2.0, 1.8, "finest", reason, reference_value=2000, placed=True)


_DT_REASON = (
    "the dashpot on the predicted full-step velocity, its first step weighted by where the contact starts "
    "(edem/forces.py), makes a damped contact second order in dt. Each member's error is the worst over 16 "
    "placements on the step grid (4 points in a step where the contact starts × 4 fractions of a step it "
    "lasts): the errors of the contact's start and end, O(dt²) each, depend on where in their steps they "
    "fall and cancel or add with the fraction of a step the contact lasts, so one run per dt samples an "
    "error that jumps between 0 and its bound (the turning ellipse's single runs fit order 1.09). Measured "
    "against the core at T_c/2000, since the rigid limit differs by the finite-stiffness error. Gravity is "
    "off: the velocities before and after are those of the steps around the contact, and gravity adds an "
    "O(g·dt) error of where the contact falls in a step (1.6e-5 at T_c/200)")


FAMILIES = (
    Family("pymunk-N", "pymunk: ellipse as an N-gon", "pymunk", "N", (8, 16, 32, 64, 128), first_impact,
           lambda base, n: (f"pymunk:{n}", base), lambda n: 1.0 / n, "1/N", "impact1_restitution", 1.0, 0.5,
           "analytic",
           "the contact vertex lies up to π/N (in the ellipse's parameter) from the true support point, so "
           "the lever arm d, which vy+ depends on most, is off by O(1/N), erratic in N; the 1/N² of the "
           "polygon's corners enters only its area and inertia, which the adapter takes from the ellipse"),
    Family("yade-clump-n", "YADE: ellipse as a clump of n inscribed spheres (k_n = 1e9)", "yade-clump", "n",
           (3, 5, 9, 17, 33), lambda seed: first_impact(with_stiffness(seed, CLUMP_STIFFNESS)),
           lambda base, n: (f"yade-clump:{n}", base), lambda n: 1.0 / n, "1/n", "impact1_omega", 1.0, None,
           "analytic-translational",
           "which sphere touches first, and where its normal points, jumps with n: convergence is not "
           "monotone (notes), so only the finest against the coarsest is checked. At the cases' k_n = 1e7 "
           "the 0.4 mm overlap spans several spheres for n ≳ 9, whose springs add: the contact stiffens with "
           "n instead of approaching the ellipse's, so the family runs at k_n = 1e9. Reference: the analytic "
           "impact at e' (YADE sizes the dashpot with the translational mass)"),
    _dt_family("edem-dt", "the ellipse lying flat",
               lambda seed: replace(tilted(seed, 0.0), name=f"{seed.name}@flat"),
               _DT_REASON + "; lying flat, its lever arm does not turn (as a circle)"),
    _dt_family("edem-dt-turning", "the ellipse at 30°, turning in contact", first_impact,
               _DT_REASON + "; tilted 30°, it turns during the contact, its lever arm with it"),
    Family("edem-k", "the core: stiffness k_n at dt = T_c/500", "edem", "k_n (N/m per m)",
           (1e6, 3e6, 1e7, 3e7, 1e8), first_impact, lambda base, k: ("edem", _stiffer(base, k)),
           lambda k: 1.0 / k, "1/k_n", "impact1_omega", 0.5, 0.3, "analytic",
           "the ellipse turns during the contact, whose duration ∝ k^-1/2, which moves the lever arm: "
           "error ∝ k^-1/2 against the rigid impact; dt = T_c/500 keeps the dt error (erratic in where "
           "the impact falls within a step) below it"),
    Family("yade-levelset-n", "YADE level sets: grid step h = b/n (collide_headon)", "yade-levelset", "n",
           (10, 20, 40, 80, 160), lambda seed: seed, lambda base, n: (f"yade-levelset:{n}", base),
           lambda n: 1.0 / n, "1/n", "body0_vy", 1.0, 0.8, "analytic",
           "no surface node sits exactly at an ellipse's tip, and the field's gradient there tilts the "
           "contact normal by about h/b: the head-on pair, symmetric in the core (vy+ = 0 by symmetry, the "
           "analytic value), leaves with a spurious vy+ ∝ h. A systematic first-order error, unlike the "
           "first wall impacts, where the lever arm is off by up to half a node spacing and the error falls "
           "unevenly in n (docs/engines/yade-levelset.md), so a fitted order there means nothing",
           case="collide_headon", groups=("collide",)),
)
QUICK_FAMILY = replace(FAMILIES[0], values=(8, 16, 32))
"""The one family of ``--quick``: three pymunk polygons, each a few hundred steps."""


@dataclass
class FamilyResult:
    family: Family
    reference: float | None
    reference_source: str
    rows: list[dict]
    """Per member: value, h, the metric's value, its absolute error (None where the run failed)."""
    order: float | None
    status: str
    message: str
    extrapolated: float | None = None
    """The metric at h → 0: Richardson's extrapolation of the two finest members with the fitted order."""


def evaluate_family(family: Family, measured: dict, reference: float | None, source: str) -> FamilyResult:
    """Errors, the fitted order and the check, from ``measured``: value -> (status, the metric's values in
    the member's placements, each a float or None). A row's metric is the member's own (its first
    placement), its error the worst over the placements."""
    rows = []
    for v in family.values:
        status, values = measured[v]
        if status == "ok" and any(x is None for x in values):
            status = "not measured"
        value = values[0]
        error = (max(abs(x - reference) for x in values) if status == "ok" and reference is not None
                 else None)
        rows.append({"value": v, "h": family.spacing(v), "metric": value, "error": error, "status": status,
                     "placements": len(values)})
    bad = sorted({r["status"] for r in rows if r["status"] != "ok"})
    if bad or reference is None:
        status = next((s for s in ("missing", "refused") if s in bad), "error")
        return FamilyResult(family, reference, source, rows, None, status,
                            "runs " + ", ".join(bad) if bad else "no reference value")
    h = np.array([r["h"] for r in rows])
    err = np.array([r["error"] for r in rows])
    if np.any(err <= 0.0):
        return FamilyResult(family, reference, source, rows, None, "error",
                            "an error of exactly 0 cannot be fitted")
    order = float(np.polyfit(np.log(h), np.log(err), 1)[0])
    (h1, v1), (h2, v2) = [(r["h"], r["metric"]) for r in rows[-2:]]
    extrapolated = v2 + (v2 - v1) / ((h1 / h2) ** order - 1.0)
    finer = err[-1] < err[0]
    fast = family.min_order is None or order >= family.min_order
    need = "finest error < coarsest"
    if family.min_order is not None:
        need += f", order ≥ {family.min_order:g}"
    message = (f"fitted order {order:.2f} (expected {family.expected_order:g}); finest {err[-1]:.3g} vs "
               f"coarsest {err[0]:.3g}; extrapolated to h → 0: {extrapolated:.4g} (reference "
               f"{reference:.4g}); check: {need}")
    return FamilyResult(family, reference, source, rows, order, "pass" if finer and fast else "fail", message,
                        extrapolated)


# --- the tilt sweep -------------------------------------------------------------------------------------

TILT_CASE = "drop_ar20_mu00"
TILTS = (0, 15, 30, 45, 60, 75, 90)
TILT_METRICS = ("impact1_restitution", "impact1_omega")
TILT_ENGINES = ("edem", "analytic", "pymunk", "yade-clump", "yade-levelset")
TILT_SKIPPED = ("yade-circle: the equal-area circle is shape-blind, its first impact is the same at every "
                "tilt (vy+/v0 = e, ω = 0), and at most tilts it would start inside the floor a first-impact "
                "case leaves just below the ellipse")
CURVE_STEP = 1.0
"""Degrees between the points of the analytic curves drawn in the tilt plot."""


def tilt_curves(seed, run_analytic) -> dict[str, np.ndarray]:
    """The analytic curves of the sweep: tilt (deg), vy+/v0 and ω at the case's e and at YADE's e'."""
    rows = []
    for deg in np.arange(0.0, 90.0 + 0.5 * CURVE_STEP, CURVE_STEP):
        case = tilted(seed, float(deg))
        rigid = run_analytic(case)
        soft = run_analytic(with_restitution(case, translational_dashpot_restitution(case, rigid)))
        rows.append([deg] + [r.impacts[0]["post"]["vy"] / -r.impacts[0]["pre"]["vy"] for r in (rigid, soft)]
                    + [r.impacts[0]["post"]["omega"] for r in (rigid, soft)])
    data = np.array(rows)
    return {"tilt": data[:, 0], "restitution": data[:, 1], "restitution_translational": data[:, 2],
            "omega": data[:, 3], "omega_translational": data[:, 4]}


# --- the seed's claims ----------------------------------------------------------------------------------

CHECKED_CLAIM_ENGINES = ("edem", "yade-levelset")
"""Engines whose verdict on a claim is checked: the core, and the true-shape level-set engine that runs the
core's contact law (the others differ in law or shape, so their verdicts are reported)."""
NOISE = 0.05
"""A claimed difference must exceed 5% (relative to the larger value): the core's frictionless first-impact
spin is within 0.5% of theory and its dt error at T_c/50 is ~1e-3, so 5% is ten times the numerical error."""


@dataclass(frozen=True)
class Claim:
    """``kind``: "differ" (the two cases' values differ by more than NOISE, every metric), "between" (the
    middle case's value lies strictly between the other two's) or "outside" (it does not)."""

    text: str
    kind: str
    cases: tuple[str, ...]
    metrics: tuple[str, ...]


CLAIMS = (
    Claim("The first impact depends on the aspect ratio (μ = 0): a/b = 1.5 and 2.0 differ by more than 5% "
          "in post-impact spin, apparent restitution and first rebound height", "differ",
          ("drop_ar15_mu00", "drop_ar20_mu00"), ("impact1_omega", "impact1_restitution", "bounce1_height")),
    Claim("The first impact depends on the aspect ratio (μ = 0.5): the same three quantities differ by more "
          "than 5%", "differ", ("drop_ar15_mu05", "drop_ar20_mu05"),
          ("impact1_omega", "impact1_restitution", "bounce1_height")),
    Claim("The first impact depends on friction (a/b = 2.0): μ = 0 and 0.5 differ by more than 5% in "
          "post-impact vx, spin, apparent restitution and first rebound height", "differ",
          ("drop_ar20_mu00", "drop_ar20_mu05"),
          ("impact1_vx", "impact1_omega", "impact1_restitution", "bounce1_height")),
    Claim("The first impact depends on friction (a/b = 1.5): the same four quantities differ by more than 5%",
          "differ", ("drop_ar15_mu00", "drop_ar15_mu05"),
          ("impact1_vx", "impact1_omega", "impact1_restitution", "bounce1_height")),
    Claim("The ellipse behaves between the circle and the rectangle: its horizontal travel and total "
          "rotation lie between theirs", "between", ("launch_circle", "launch_ellipse", "launch_rectangle"),
          ("travel_x", "rotation")),
    Claim("So do its first-impact vx and apparent restitution", "between",
          ("launch_circle", "launch_ellipse", "launch_rectangle"), ("impact1_vx", "impact1_restitution")),
    Claim("But not its first-impact spin and first rebound height: the ellipse's lie outside the range of "
          "the circle's and the rectangle's", "outside",
          ("launch_circle", "launch_ellipse", "launch_rectangle"), ("impact1_omega", "bounce1_height")),
)


def relative_difference(x: float, y: float) -> float:
    return abs(x - y) / max(abs(x), abs(y)) if max(abs(x), abs(y)) > 0.0 else 0.0


def evaluate_claim(claim: Claim, values: dict) -> tuple[bool | None, str]:
    """Whether the claim holds for one engine's ``values`` (case -> metric -> value), and the measurements;
    None when a value is missing."""
    try:
        got = [[values[c][m] for c in claim.cases] for m in claim.metrics]
    except KeyError as exc:
        return None, f"not measured: {exc.args[0]}"
    parts, holds = [], True
    for m, vals in zip(claim.metrics, got, strict=True):
        shown = " / ".join(f"{v:.4g}" for v in vals)
        if claim.kind == "differ":
            rel = relative_difference(*vals)
            ok = rel > NOISE
            shown += f" ({rel:.0%})"
        else:
            inside = min(vals[0], vals[2]) < vals[1] < max(vals[0], vals[2])
            ok = inside if claim.kind == "between" else not inside
        holds &= ok
        parts.append(f"{m} {shown}{'' if ok else ' ✗'}")
    return holds, "; ".join(parts)
