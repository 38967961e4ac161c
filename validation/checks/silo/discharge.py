"""The silo's measurement and its checks: each run's discharge rate W from its outflow record, the fits of
Beverloo's law (the free exponent, C and k at 3/2) against the published values, the disc silo in a second
engine with the same law, and the ellipses' rate and clogs against the discs'."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...compare import Row
from .cases import (
    CLOG_AFTER,
    CLOG_OFFSETS,
    CLOG_WIDTHS,
    DENSITY,
    DIAMETER,
    MEASURE,
    REFERENCE,
    TRANSIENT,
    WIDTHS,
    WINDOWS,
    Silo,
    packing_fraction,
)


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


EXPONENT, EXPONENT_TOL, K_RANGE = 1.5, 0.15, (1.0, 3.0)
QUICK_BAND = 0.3
"""``--quick``'s one short run: W within 30 % of the published law."""
AGREE, SIGMAS = 0.10, 3.0
"""The disc silo's W in the reference agrees within 10 % or within 3 combined standard errors."""
PUBLISHED = (("Staron, Lagrée & Popinet 2014 (rigid discs, μ = 0.5)", 1.22, 2.17),
             ("Bhateja 2017 (soft discs; by the density used)", "1.2–1.5", None))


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

def _discharges(runs: list[tuple], outcomes: dict) -> tuple[dict, list]:
    """Each run's discharge ((Silo, engine) -> Discharge) and its line of the report's table."""
    measured, out_runs = {}, []
    for silo, case, engine in runs:
        outcome = outcomes[(case.name, engine)]
        if outcome.status != "ok":
            out_runs.append((silo, engine, None, outcome.status, outcome.message))
            continue
        got = discharge(outcome.result.outflow, case.duration, silo.transient)
        measured[(silo, engine)] = got
        out_runs.append((silo, engine, got, "clogged" if got.clogged else "ok",
                         f"{got.exits} grains measured"))
    return measured, out_runs


def _packing_fractions(runs: list[tuple]) -> dict:
    """Each shape's φ of the fill as its widest silo holds it."""
    widest = {}
    for silo, case, _ in runs:
        if not silo.offset and silo.d_over >= widest.get(silo.shape, (0, None))[0]:
            widest[silo.shape] = (silo.d_over, case)
    return {shape: packing_fraction(case) for shape, (_, case) in widest.items()}


def _fits(disc: list, phi: dict, fits: dict) -> list[Row]:
    """The fits of the disc silos' rates (into ``fits``) and their rows: the free exponent, k and C."""
    name = "silo_circles"
    x = np.array([d for d, _ in disc], dtype=float)
    w = np.array([m.rate for _, m in disc])
    se = np.array([m.se for _, m in disc])
    (a, k_free, n), (_, sk_free, sn) = fit_free(x, w, se)
    fits["free"] = (a, k_free, n, sk_free, sn)
    holds = abs(n - EXPONENT) <= EXPONENT_TOL
    rows = [Row(name, "Beverloo exponent n (free fit)", "1", "edem", float(n), EXPONENT,
                "Beverloo's law (3/2)", None, "pass" if holds else "fail",
                f"n = {n:.3f} ± {sn:.3f} over D/d = {', '.join(f'{d:g}' for d in x)}; checked within "
                f"{EXPONENT} ± {EXPONENT_TOL} (issue 13: the spread of 2D DEM and experiments)")]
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
    return rows


def _law_rows(disc: list, runs: list[tuple], phi: dict, fits: dict) -> list[Row]:
    """Beverloo's law on the disc silos: fitted with four or more steady ones, else (``--quick``'s one short
    run) that run's rate against the published law, else an error."""
    if len(disc) >= 4:
        return _fits(disc, phi, fits)
    if len(disc) == 1 and len(runs) == 1:  # --quick: the one short run against the published law
        d_over, m = disc[0]
        rho = phi["circle"] * DENSITY
        law = 1.22 * rho * math.sqrt(9.81) * (DIAMETER * (d_over - 2.17)) ** 1.5
        holds = abs(m.rate - law) <= QUICK_BAND * law
        return [Row(runs[0][1].name, "discharge rate W", "kg/s/m", "edem", m.rate, law,
                    "Beverloo with Staron et al.'s C = 1.22, k = 2.17 (ρ = φ ρ_p)", None,
                    "pass" if holds else "fail",
                    f"{m.rate:.4g} ± {m.se:.2g} over {m.exits} grains, {m.rate / law - 1:+.1%} of the "
                    f"law; checked within {QUICK_BAND:.0%}: a short run (s.e. ≈ 10 %) and the "
                    "published C's spread (1.2–1.5)")]
    return [Row("silo_circles", "Beverloo exponent n (free fit)", "1", "edem", None, EXPONENT,
                "Beverloo's law (3/2)", None, "error",
                f"{len(disc)} disc silos discharged steadily: at least 4 are needed for the fits")]


def _reference_rows(measured: dict) -> list[Row]:
    """The disc silos in REFERENCE against the core's, the same law."""
    rows = []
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
    return rows


def _shape_rows(measured: dict) -> list[Row]:
    """The ellipses' rate against the discs' at each width, and how many runs clogged (shown, not checked)."""
    rows = []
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
    return rows


def evaluate(runs: list[tuple], outcomes: dict) -> Result:
    """The family's rows from the runs' ``outcomes`` ((case name, engine) -> Outcome)."""
    measured, out_runs = _discharges(runs, outcomes)
    phi = _packing_fractions(runs)
    fits = {}
    disc = [(s.d_over, m) for (s, e), m in sorted(measured.items(), key=lambda kv: kv[0][0].d_over)
            if e == "edem" and s.shape == "circle" and not s.offset and not m.clogged]
    rows = _law_rows(disc, runs, phi, fits) + _reference_rows(measured) + _shape_rows(measured)
    return Result(out_runs, fits, rows, phi)
