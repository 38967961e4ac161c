"""A flat-bottomed 2D silo against Beverloo's law (issue 13, item 3): discharge rate W against the orifice
width D, W = C ρ √g (D − k d)^{3/2}.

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

``python -m edem_validation.silo`` writes the packings (about two minutes).
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .make_mass_cases import body_dicts, body_table, clear, rows, write_csv

CASES = Path(__file__).resolve().parent / "cases" / "silo"
DIAMETER = 0.004
"""Mean grain diameter d (m); each diameter uniform within ±10 % of it."""
DENSITY = 2500.0
"""Grain density (kg/m³, per metre of thickness)."""
CONTACT = {"stiffness": 1.0e6, "restitution": 0.5, "friction": 0.5, "tangential_stiffness_ratio": 1.0}
PACKING_WIDTH = 50
"""The settled packings' width (in d): the widest silo's, 2.5 × 20 d."""
PACKING_BODIES = {"circle": 3300, "ellipse": 3300}
WIDTHS = (6, 8, 11, 15, 20)
"""Orifice widths D/d (issue 13: at least five between 5 and 20)."""
FILL = 1.3
"""Fill depth in silo widths (Mankoc: at least about 1.2)."""
TRANSIENT = 0.15
"""Seconds after the opening left out of the measurement."""
WINDOWS = 10
MEASURE = {6: 0.6, 8: 0.45, 11: 0.3, 15: 0.25, 20: 0.2}
"""Seconds measured after the transient, per D/d: a few hundred grains at each width (the rate grows as
(D/d − 2)^1.5: ≈ 300 grains/s at D = 6 d, ≈ 4700/s at 20 d)."""
STEPS_PER_CONTACT = 20
"""dt = T_c/20 (:func:`edem.timestep.resolved_dt`; ζ < ½ here): 2.5 times the core's default step (T_c/50),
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
    from edem.case import case_from_dict
    from edem.fast import run_fast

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
    result = run_fast(case_from_dict(data))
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

    from edem.case import case_from_dict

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
    from edem.timestep import resolved_dt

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


@dataclass
class Discharge:
    """W (kg/s per metre) of one run: mean ± standard error over the windows, the window rates, and whether
    the run clogged (then W is that of its flowing part, and not fitted)."""

    rate: float
    se: float
    windows: np.ndarray
    clogged: bool
    exits: int


def discharge(outflow: np.ndarray, duration: float, transient: float = TRANSIENT) -> Discharge:
    """W from an outflow record (t, body, mass) over [transient, duration] in WINDOWS windows."""
    edges = np.linspace(transient, duration, WINDOWS + 1)
    t, mass = outflow[:, 0], outflow[:, 2]
    windows = np.array([mass[(t >= lo) & (t < hi)].sum() / (hi - lo)
                        for lo, hi in zip(edges[:-1], edges[1:], strict=True)])
    clogged = len(t) == 0 or t.max() < duration - CLOG_AFTER
    mean, se = float(windows.mean()), float(windows.std(ddof=1) / math.sqrt(WINDOWS))
    return Discharge(mean, se, windows, clogged, int(np.count_nonzero(t >= transient)))


CLOG_WIDTHS = WIDTHS[:2]
"""The widths at which the ellipses run as an ensemble of windows (issue 13: their clogging frequency; the
discs' one window each)."""
CLOG_OFFSETS = (0, 7, 14)
"""The windows' offsets (d) of those ensembles: distinct, partly overlapping realisations of the fill."""
REFERENCE = "yade-circle"
"""The engine of the disc silo's same-law check."""
EXPONENT, EXPONENT_TOL, K_RANGE = 1.5, 0.15, (1.0, 3.0)
QUICK_WIDTH, QUICK_TRANSIENT, QUICK_MEASURE = 11, 0.1, 0.1
"""``--quick``'s disc silo: D = 11 d, 0.1 s of transient, 0.1 s measured (about 140 grains)."""
QUICK_BAND = 0.3
"""``--quick``'s one short run: W within 30 % of the published law."""
AGREE, SIGMAS = 0.10, 3.0
"""The disc silo's W in the reference agrees within 10 % or within 3 combined standard errors."""
PUBLISHED = (("Staron, Lagrée & Popinet 2014 (rigid discs, μ = 0.5)", 1.22, 2.17),
             ("Bhateja 2017 (soft discs; by the density used)", "1.2–1.5", None))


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


def fit_free(x, w, se):
    """W = A (x − k)^n, x = D/d: (A, k, n) and their standard errors."""
    from scipy.optimize import curve_fit

    def model(x, a, k, n):
        return a * np.clip(x - k, 1e-9, None) ** n

    p, cov = curve_fit(model, x, w, p0=(w[-1] / (x[-1] - 2.0) ** 1.5, 2.0, 1.5), sigma=se,
                       absolute_sigma=True, maxfev=20000)
    return p, np.sqrt(np.diag(cov))


def fit_beverloo(x, w, se, rho: float):
    """W = C ρ √g d^{3/2} (x − k)^{3/2}: (C, k) and their standard errors, for the density ``rho``."""
    from scipy.optimize import curve_fit

    scale = rho * math.sqrt(9.81) * DIAMETER ** 1.5

    def model(x, c, k):
        return c * scale * np.clip(x - k, 1e-9, None) ** 1.5

    p, cov = curve_fit(model, x, w, p0=(1.2, 2.0), sigma=se, absolute_sigma=True, maxfev=20000)
    return p, np.sqrt(np.diag(cov))


@dataclass
class Result:
    """The family's outcome: each run's discharge (None where it did not run), the fits, the rows."""

    runs: list  # (Silo, engine, Discharge | None, status, message)
    fits: dict
    rows: list
    phi: dict


def evaluate(runs: list[tuple], outcomes: dict):
    """The family's rows from the runs' ``outcomes`` ((case name, engine) -> Outcome)."""
    from .compare import Row

    measured, out_runs, rows = {}, [], []
    for silo, case, engine in runs:
        outcome = outcomes[(case.name, engine)]
        if outcome.status != "ok":
            out_runs.append((silo, engine, None, outcome.status, outcome.message))
            continue
        got = discharge(outcome.result.outflow, case.duration, silo.transient)
        measured[(silo, engine)] = got
        out_runs.append((silo, engine, got, "clogged" if got.clogged else "ok",
                         f"{got.exits} grains measured"))
    widest = {}  # each shape's fill as its widest silo holds it
    for silo, case, _ in runs:
        if not silo.offset and silo.d_over >= widest.get(silo.shape, (0, None))[0]:
            widest[silo.shape] = (silo.d_over, case)
    phi = {shape: packing_fraction(case) for shape, (_, case) in widest.items()}
    fits = {}
    disc = [(s.d_over, m) for (s, e), m in sorted(measured.items(), key=lambda kv: kv[0][0].d_over)
            if e == "edem" and s.shape == "circle" and not s.offset and not m.clogged]
    name = "silo_circles"
    if len(disc) >= 4:
        x = np.array([d for d, _ in disc], dtype=float)
        w = np.array([m.rate for _, m in disc])
        se = np.array([m.se for _, m in disc])
        (a, k_free, n), (_, sk_free, sn) = fit_free(x, w, se)
        fits["free"] = (a, k_free, n, sk_free, sn)
        holds = abs(n - EXPONENT) <= EXPONENT_TOL
        rows.append(Row(name, "Beverloo exponent n (free fit)", "1", "edem", float(n), EXPONENT,
                        "Beverloo's law (3/2)", None, "pass" if holds else "fail",
                        f"n = {n:.3f} ± {sn:.3f} over D/d = {', '.join(f'{d:g}' for d in x)}; checked within "
                        f"{EXPONENT} ± {EXPONENT_TOL} (issue 13: the spread of 2D DEM and experiments)"))
        for label, rho in (("grain", DENSITY), ("bulk", phi.get("circle", math.nan) * DENSITY)):
            (c, k), (sc, sk) = fit_beverloo(x, w, se, rho)
            fits[label] = (c, k, sc, sk, rho)
        c, k, sc, sk, _ = fits["bulk"]
        inside = K_RANGE[0] <= k <= K_RANGE[1]
        rows.append(Row(name, "Beverloo k (n = 3/2)", "d", "edem", float(k), 2.17,
                        "Staron, Lagrée & Popinet 2014 (rigid discs, μ = 0.5): k = 2.17", None,
                        "pass" if inside else "fail",
                        f"k = {k:.2f} ± {sk:.2f}; checked in [{K_RANGE[0]:g}, {K_RANGE[1]:g}] (issue 13: the "
                        "range of published 2D values)"))
        cg = fits["grain"]
        rows.append(Row(name, "Beverloo C (n = 3/2, bulk density φρ_p)", "1", "edem", float(c), 1.22,
                        "Staron, Lagrée & Popinet 2014 (C = 1.22); Bhateja 2017: 1.2–1.5 by the density",
                        None, "info", f"C = {c:.3f} ± {sc:.3f} with ρ = φ ρ_p (φ = "
                        f"{phi.get('circle', math.nan):.3f}); C = {cg[0]:.3f} ± {cg[2]:.3f} with ρ = ρ_p"))
    elif len(disc) == 1 and len(runs) == 1:  # --quick: the one short run against the published law
        d_over, m = disc[0]
        rho = phi["circle"] * DENSITY
        law = 1.22 * rho * math.sqrt(9.81) * (DIAMETER * (d_over - 2.17)) ** 1.5
        holds = abs(m.rate - law) <= QUICK_BAND * law
        rows.append(Row(runs[0][1].name, "discharge rate W", "kg/s/m", "edem", m.rate, law,
                        "Beverloo with Staron et al.'s C = 1.22, k = 2.17 (ρ = φ ρ_p)", None,
                        "pass" if holds else "fail",
                        f"{m.rate:.4g} ± {m.se:.2g} over {m.exits} grains, {m.rate / law - 1:+.1%} of the "
                        f"law; checked within {QUICK_BAND:.0%}: a short run (s.e. ≈ 10 %) and the "
                        "published C's spread (1.2–1.5)"))
    else:
        rows.append(Row(name, "Beverloo exponent n (free fit)", "1", "edem", None, EXPONENT,
                        "Beverloo's law (3/2)", None, "error",
                        f"{len(disc)} disc silos discharged steadily: at least 4 are needed for the fits"))
    for (silo, engine), m in measured.items():
        if engine != REFERENCE:
            continue
        core = measured.get((silo, "edem"))
        if core is None or core.clogged or m.clogged:
            rows.append(Row(silo.name, "discharge rate W", "kg/s/m", engine, m.rate, None,
                            "edem (the core), the same law", None, "error",
                            "a run clogged or failed: no steady rate to compare"))
            continue
        combined = math.hypot(core.se, m.se)
        diff = m.rate - core.rate
        holds = abs(diff) <= max(AGREE * core.rate, SIGMAS * combined)
        rows.append(Row(silo.name, "discharge rate W", "kg/s/m", engine, m.rate, core.rate,
                        "edem (the core), the same law", None, "pass" if holds else "fail",
                        f"{engine} {m.rate:.4g} ± {m.se:.2g}, core {core.rate:.4g} ± {core.se:.2g}: "
                        f"{diff / core.rate:+.1%}, checked within {AGREE:.0%} or {SIGMAS:g} combined s.e. "
                        f"({SIGMAS * combined:.3g}): the same linear law and set-up, YADE's walls as facets"))
    for d_over in WIDTHS:
        disc_m, ell = measured.get((Silo("circle", d_over), "edem")), measured.get((Silo("ellipse", d_over),
                                                                                    "edem"))
        if disc_m and ell and not disc_m.clogged and not ell.clogged:
            ratio = ell.rate / disc_m.rate
            err = ratio * math.hypot(ell.se / ell.rate, disc_m.se / disc_m.rate)
            rows.append(Row(f"silo_ellipses_D{d_over}", "W(ellipses a/b = 2) / W(discs)", "1", "edem",
                            ratio, None, "the disc silo (equal areas)", None, "info",
                            f"{ratio:.3f} ± {err:.3f}"))
    for shape in ("circle", "ellipse"):
        for d_over in CLOG_WIDTHS:
            ens = [measured.get((Silo(shape, d_over, o), "edem")) for o in CLOG_OFFSETS]
            ens = [m for m in ens if m is not None]
            if ens:
                clogs = sum(m.clogged for m in ens)
                share = float(clogs / len(ens))
                rows.append(Row(f"silo_{shape}s_D{d_over}", "runs clogged", "1", "edem", share,
                                None, f"{len(ens)} windows of the fill", None, "info",
                                f"{clogs} of {len(ens)} runs clogged (no grain out in the last "
                                f"{CLOG_AFTER:g} s of {TRANSIENT + MEASURE[d_over]:g} s)"))
    return Result(out_runs, fits, rows, phi)


if __name__ == "__main__":
    if sys.argv[1:] == ["--write"] or not sys.argv[1:]:
        write_packings()
