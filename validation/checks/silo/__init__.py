"""A flat-bottomed 2D silo against Beverloo's law: the discharge rate W of polydisperse discs (and of
equal-area ellipses a/b = 2) against the orifice width D, W = C ρ √g (D − k d)^{3/2}; its set-up in
:mod:`.cases`, its measurement, fits and checks in :mod:`.discharge`. Only with ``--cases '*'`` and the core;
``--quick`` runs one short disc silo.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from ...cells import ROW_HEAD, g, row_cells
from ...check import Check, Found, Planned, failures, message_failure
from ...plots import save
from ...runner import Job
from . import cases, discharge
from .cases import DIAMETER, FILL, REFERENCE, TRANSIENT, WINDOWS

HEADING = "Silo discharge: Beverloo's law"


class Silo(Check):
    """The longest runs of all (minutes each), first into the pool; only with ``--cases '*'`` and the core.
    Its rows are in its section and results.csv, not in the report's table of every row."""

    name = "silo"
    priority = 3
    listed = False

    def plan(self, context):
        names = context.names
        runs = cases.plan(names, context.quick) if "edem" in names and context.every_case else []
        return Planned([Job(case, engine, ()) for _, case, engine in runs], runs, f"{len(runs)} silo runs")

    def evaluate(self, planned, results):
        if not planned.data:
            return Found()
        result = discharge.evaluate(planned.data, results.outcomes)
        rows = result.rows
        return Found(rows, failures=failures(rows, HEADING, message_failure("silo")),
                     matrix={HEADING: rows} if rows else {}, data=result)

    def section(self, found, page):
        if found.data is not None:
            _section(found.data, page)


def _section(result, page) -> None:
    """Each run's discharge rate, the Beverloo fits beside the published values, the plot."""
    doc = page.doc
    doc.h(2, HEADING)
    doc.p("A flat-bottomed 2D silo of polydisperse discs (±10 %, d = "
          f"{DIAMETER * 1e3:g} mm, μ = 0.5, e = 0.5, k_n = 1e6 N/m per m), width max(2.5 D, D + 30 d) "
          f"and fill {FILL:g} widths (Mankoc et al. 2007's rules for a rate independent of both), every "
          "grain that leaves put back at rest above the fill. W: the outflow record's mass rate over "
          f"{WINDOWS} windows after a {TRANSIENT:g} s transient, mean ± standard error. "
          "References: Beverloo's exponent 3/2; k and C of Staron, Lagrée & Popinet (EPJE 37:5, 2014: "
          "rigid discs, μ = 0.5, C = 1.22, k = 2.17) and Bhateja (2017: C ≈ 1.2–1.5 by the density used); "
          f"the disc silo in {REFERENCE} with the same law (within {discharge.AGREE:.0%} or "
          f"{discharge.SIGMAS:g} combined standard errors). The equal-area ellipses (a/b = 2) are measured "
          "against the discs (no published 2D rate to check them against; Tang & Behringer 2016: aligned "
          "elongated grains arch and clog more).")
    doc.img(plot(result, page.plots / "silo.png"), "discharge rate against D − k d")
    doc.table(["run", "shape", "D/d", "engine", "W (kg/s/m)", "s.e.", "grains measured", "status", "note"],
              [[s.name, s.shape, s.d_over, engine, g(got.rate if got else None, 4),
                g(got.se if got else None, 2), got.exits if got else "—", status, message]
               for s, engine, got, status, message in result.runs])
    doc.table(["fit or source", "exponent n", "k (d)", "C", "ρ (kg/m³)"], _fits(result.fits))
    doc.table(["case"] + ROW_HEAD, [[r.case] + row_cells(r) for r in result.rows])


def _fits(fits: dict) -> list[list]:
    """The fits beside the published values."""
    out = []
    if "free" in fits:
        a, k, n, sk, sn = fits["free"]
        out.append(["W = A (D − k d)^n, all free", f"{n:.3f} ± {sn:.3f}", f"{k:.2f} ± {sk:.2f}", "—", "—"])
    for label in ("grain", "bulk"):
        if label in fits:
            c, k, sc, sk, rho = fits[label]
            out.append([f"W = C ρ √g (D − k d)^3/2, ρ = {'ρ_p' if label == 'grain' else 'φ ρ_p'}", "3/2",
                        f"{k:.2f} ± {sk:.2f}", f"{c:.3f} ± {sc:.3f}", f"{rho:.4g}"])
    for source, c, k in discharge.PUBLISHED:
        out.append([source, "3/2", g(k, 3) if k else "—", str(c), "—"])
    return out


def plot(result, path):
    """Discharge rate W against D − k d (k of the 3/2 fit with the grains' density), log-log: each engine's
    and shape's runs with their standard errors, that fit and the free fit."""
    fig = Figure(figsize=(8, 5.5), layout="constrained")
    ax = fig.subplots()
    k = result.fits["grain"][1] if "grain" in result.fits else 2.0
    groups: dict = {}
    for silo, engine, got, status, _ in result.runs:
        if got is not None and not silo.offset and status == "ok":
            groups.setdefault((silo.shape, engine), []).append((silo.d_over, got.rate, got.se))
    for n, ((shape, engine), runs) in enumerate(sorted(groups.items())):
        x, w, se = np.array(sorted(runs)).T
        ax.errorbar(x - k, w, yerr=se, fmt="os^v"[n % 4], ms=5, capsize=2,
                    label=f"{engine}: {'discs' if shape == 'circle' else 'ellipses a/b = 2'}")
    if "grain" in result.fits:
        c, k, _, _, rho = result.fits["grain"]
        grid = np.linspace(max(0.5, min(r[0] for runs in groups.values() for r in runs) - k - 0.5), 20.0, 50)
        ax.plot(grid, c * rho * np.sqrt(9.81) * DIAMETER ** 1.5 * grid ** 1.5, "-", color="k", lw=1,
                label=f"W = C ρ_p √g (D − k d)^3/2: C = {c:.3f}, k = {k:.2f}")
    if "free" in result.fits:
        a, k_free, n_free, _, _ = result.fits["free"]
        grid = np.linspace(3.0, 20.0, 50)
        ax.plot(grid + k_free - k, a * grid ** n_free, ":", color="grey", lw=1,
                label=f"free fit: n = {n_free:.2f}, k = {k_free:.2f}")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(f"(D − k d)/d, k = {k:.2f}")
    ax.set_ylabel("discharge rate W (kg/s per m)")
    ax.set_title("2D flat-bottomed silo: Beverloo's law", fontsize=10)
    ax.legend(fontsize=7)
    return save(fig, path)


CHECK = Silo()
