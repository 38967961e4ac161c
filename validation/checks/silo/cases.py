"""The silo's set-up: a flat-bottomed 2D silo (its discharge rate W against the orifice width D is checked
against Beverloo's law, W = C ρ √g (D − k d)^{3/2}, in :mod:`.discharge`).

Set-up (Mankoc et al., Granular Matter 9:407, 2007: a rate independent of the silo needs a width over
2.5 D and over D + 30 d, and a fill deeper than about 1.2 widths): polydisperse discs, diameter uniform
within ±10 % of d = :data:`DIAMETER`, glass-like (ρ = 2500 kg/m³ per metre of thickness), μ = 0.5 (walls
too), e = 0.5, k_n = 1e6 N/m per metre (an overlap under 1 % of d at the bottom of the fill); a silo of width
max(2.5 D, D + 30 d) (rounded up to whole d) filled to 1.3 widths, for D/d in :data:`WIDTHS`. The fill is
cut from one settled packing per shape (:func:`write_packings`, 50 d wide, about 62 d deep: a window of
the silo's width at an offset, each body whose bounding circle lies inside it), so that several offsets give
several realisations (the ensemble). The bottom is two segments with the orifice between them; a sink
below it puts every grain that leaves back at rest in a band 2–12 d above the fill (the head stays
constant).

Measurement: the outflow record (t, body, mass) after :data:`TRANSIENT` s (the flow settling from the
opening), in :data:`WINDOWS` equal windows; W is their mean mass rate ± its standard error. Fits (scipy's
``curve_fit``, weighted by the standard errors): W = A (D − k d)^n with n free (expect 1.5), then
W = C ρ √g (D − k d)^{3/2} with C and k, each with its uncertainty. C is given for both density
conventions: ρ the grains' (ρ_p) and the bulk's (φ ρ_p, φ the fill's packing fraction).

Published: discrete rigid discs, μ = 0.5: C = 1.22, k = 2.17 (Staron, Lagrée & Popinet, EPJE 37:5, 2014);
soft-disc DEM: C ≈ 1.2–1.5 depending on the density used (Bhateja 2017). Aligned elongated grains (a/b = 2)
arch and clog more than discs (Tang & Behringer, EPL 114:34002, 2016): the same silo with equal-area
ellipses (a/b = 2) gives their rate relative to the discs' and how often they clog at the two smallest D.

``python -m edem_validation.checks.silo`` writes the packings (about two minutes).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...make_mass_cases import body_dicts, body_table, clear, rows, write_csv

CASES = Path(__file__).resolve().parents[2] / "cases" / "silo"
DIAMETER = 0.004
"""Mean grain diameter d (m); each diameter uniform within ±10 % of it."""
DENSITY = 2500.0
"""Grain density (kg/m³, per metre of thickness)."""
CONTACT = {"stiffness": 1.0e6, "restitution": 0.5, "friction": 0.5, "tangential_stiffness_ratio": 1.0}
PACKING_WIDTH = 50
"""The settled packings' width (in d): the widest silo's, 2.5 × 20 d."""
PACKING_BODIES = {"circle": 3300, "ellipse": 3300}
WIDTHS = (6, 8, 11, 15, 20)
"""Orifice widths D/d: five between 5 and 20."""
FILL = 1.3
"""Fill depth in silo widths (Mankoc: at least about 1.2)."""
TRANSIENT = 0.15
"""Seconds after the opening left out of the measurement."""
WINDOWS = 10
MEASURE = {6: 0.6, 8: 0.45, 11: 0.3, 15: 0.25, 20: 0.2}
"""Seconds measured after the transient, per D/d: a few hundred grains at each width (the rate grows as
(D/d − 2)^1.5: ≈ 300 grains/s at D = 6 d, ≈ 4700/s at 20 d)."""
STEPS_PER_CONTACT = 20
"""dt = T_c/20 (:func:`edem.resolved_dt`; ζ < ½ here): 2.5 times the core's default step (T_c/50),
within its accuracy limit T_c/10 and a seventh of the packing's stability limit; the dt family measures the
first impact's restitution error there at about 1e-5 (docs/theory.md), far below the discharge's standard
error."""
CLOG_AFTER = 0.1
"""A run has clogged if no grain left in its last this many seconds (a few hundred mean intervals)."""

def silo_width(d_over: int) -> int:
    """The silo's width in d: max(2.5 D, D + 30 d), rounded up."""
    return math.ceil(max(2.5 * d_over, d_over + 30))


def packing_path(shape: str) -> Path:
    return CASES / f"packing_{shape}s.csv"


def grains(rng, n: int, shape: str) -> tuple[np.ndarray, np.ndarray]:
    """Semi-axes of ``n`` grains: discs of diameter uniform in d (1 ± 0.1), ellipses a/b = 2 of the same
    areas (a = r√2, b = r/√2)."""
    r = 0.5 * DIAMETER * rng.uniform(0.9, 1.1, n)
    return (r, r.copy()) if shape == "circle" else (r * math.sqrt(2.0), r / math.sqrt(2.0))


def settled_packing(shape: str, seed: int = 7) -> list[dict]:
    """The packing of ``shape``: PACKING_BODIES grains on a loose lattice poured into a box PACKING_WIDTH d
    wide with the silo's contact law, settled, each grain then shrunk to clear its overlaps."""
    from edem import case_from_dict, run

    rng = np.random.default_rng(seed)
    n, width = PACKING_BODIES[shape], PACKING_WIDTH * DIAMETER
    a, b = grains(rng, n, shape)
    angle = rng.uniform(0.0, math.pi, n) if shape == "ellipse" else np.zeros(n)
    table = body_table(shape, a, b, rows(a, b, angle, 0.0, width, 0.0, gap=2e-4), angle)
    for row in table:
        row["density"] = DENSITY
    walls = [{"point": [0.0, 0.0], "normal": [0.0, 1.0]}, {"point": [0.0, 0.0], "normal": [1.0, 0.0]},
             {"point": [width, 0.0], "normal": [-1.0, 0.0]}]
    data = {"name": f"packing_{shape}s", "duration": 0.8, "contact": CONTACT, "walls": walls,
            "output_interval": 0.8, "impacts": "none", "bodies": body_dicts(table)}
    result = run(case_from_dict(data))
    for row, final in zip(table, result.final, strict=True):
        row.update(x=final["x"], y=final["y"], angle=math.degrees(final["angle"]))
    return clear(table, walls)


def write_packings() -> None:
    CASES.mkdir(exist_ok=True)
    for shape in ("circle", "ellipse"):
        write_csv(packing_path(shape), settled_packing(shape))


@dataclass(frozen=True)
class Silo:
    """One silo run: ``shape`` grains, orifice D = ``d_over`` d, the packing's window at ``offset`` d."""

    shape: str
    d_over: int
    offset: int = 0
    quick: bool = False  # ``--quick``'s shorter run (QUICK_TRANSIENT, QUICK_MEASURE)

    @property
    def name(self) -> str:
        return (f"silo_{self.shape}s_D{self.d_over}" + (f"@{self.offset}" if self.offset else "")
                + ("@quick" if self.quick else ""))

    @property
    def transient(self) -> float:
        return QUICK_TRANSIENT if self.quick else TRANSIENT

    @property
    def duration(self) -> float:
        return self.transient + (QUICK_MEASURE if self.quick else MEASURE[self.d_over])


def silo_case(silo: Silo):
    """The case of ``silo``: its window of the packing, the bottom's two segments, the sink and its band."""
    import csv

    from edem import case_from_dict

    d, w = DIAMETER, silo_width(silo.d_over) * DIAMETER
    x0, top = silo.offset * d, FILL * w
    with open(packing_path(silo.shape), newline="") as fh:
        table = list(csv.DictReader(fh))
    window = []  # the rows whose bounding circle lies inside the silo, x from its left wall
    for row in table:
        row = {k: v if k in ("shape", "b") else float(v) for k, v in row.items()}
        r = max(row["a"], float(row["b"] or 0.0))
        row["x"] -= x0
        if r <= row["x"] <= w - r and row["y"] <= top:
            window.append(dict(row, b=row["b"] and float(row["b"])))
    bodies = body_dicts(window)
    fill = max(b["position"][1] for b in bodies)
    half = 0.5 * (w - silo.d_over * d)
    walls = [{"point": [0.0, 0.0], "normal": [1.0, 0.0]}, {"point": [w, 0.0], "normal": [-1.0, 0.0]},
             {"start": [0.0, 0.0], "end": [half, 0.0]}, {"start": [w - half, 0.0], "end": [w, 0.0]}]
    duration = silo.duration
    data = {"name": silo.name, "duration": duration, "output_interval": duration, "impacts": "none",
            "description": f"2D silo, {silo.shape}s, orifice D = {silo.d_over} d, width {w / d:.0f} d, "
                           f"fill {fill / w:.2f} widths",
            "contact": CONTACT, "walls": walls, "bodies": bodies,
            "sinks": [{"region": [-w, -40 * d, 2 * w, -3 * d],
                       "reinsert_region": [d, fill + 2 * d, w - d, fill + 12 * d]}]}
    from edem import resolved_dt

    data["dt"] = resolved_dt(case_from_dict(data, CASES / f"{silo.name}.toml"), STEPS_PER_CONTACT)
    return case_from_dict(data, CASES / f"{silo.name}.toml")


def packing_fraction(case) -> float:
    """Area fraction of the grains whose centres lie in the fill's middle third (height) away from the
    walls by 3 d: the bulk density's φ."""
    d = DIAMETER
    w = case.walls[1].point[0]
    fill = max(b.position[1] for b in case.bodies)
    lo, hi = fill / 3.0, 2.0 * fill / 3.0
    area = sum(b.shape.area for b in case.bodies
               if lo <= b.position[1] <= hi and 3 * d <= b.position[0] <= w - 3 * d)
    return area / ((hi - lo) * (w - 6 * d))


CLOG_WIDTHS = WIDTHS[:2]
"""The widths at which the ellipses run as an ensemble of windows (their clogging frequency; the discs' one
window each)."""
CLOG_OFFSETS = (0, 7, 14)
"""The windows' offsets (d) of those ensembles: distinct, partly overlapping realisations of the fill."""
REFERENCE = "yade-circle"
"""The engine of the disc silo's same-law check."""
QUICK_WIDTH, QUICK_TRANSIENT, QUICK_MEASURE = 11, 0.1, 0.1
"""``--quick``'s disc silo: D = 11 d, 0.1 s of transient, 0.1 s measured (about 140 grains)."""


def silos() -> list[Silo]:
    """Every run of the family: both shapes at every width, the ellipses' clogging ensembles' extra
    windows."""
    out = [Silo(shape, w) for shape in ("circle", "ellipse") for w in WIDTHS]
    out += [Silo("ellipse", w, o) for w in CLOG_WIDTHS for o in CLOG_OFFSETS if o]
    return out


def plan(engine_names, quick: bool) -> list[tuple]:
    """(Silo, case, engine) of every run: the full family (the disc silo also in REFERENCE if it is
    among ``engine_names``), or in ``--quick`` one short disc silo (QUICK_WIDTH)."""
    if quick:
        silo = Silo("circle", QUICK_WIDTH, quick=True)
        return [(silo, silo_case(silo), "edem")]
    runs = [(silo, silo_case(silo), "edem") for silo in silos()]
    if REFERENCE in engine_names:
        runs += [(silo, case, REFERENCE) for silo, case, _ in runs
                 if silo.shape == "circle" and not silo.offset]
    return runs
