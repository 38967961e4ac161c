"""The report's figures (matplotlib, Agg, PNG): trajectory overlays with residuals, energy histories,
mass-model snapshots, log-log convergence with the expected slope, and the tilt sweep. Each function writes
one file and returns its path; none touches pyplot's global state."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PatchCollection
from matplotlib.figure import Figure
from matplotlib.patches import Ellipse

from .frontier import THRESHOLDS
from .metrics import METRICS

DPI = 80
QUANTITIES = {"x": "x (m)", "y": "y (m)", "angle": "angle (rad)", "omega": "ω (rad/s)"}
ASPECT_RANGE = (1.0, 2.5)
"""The snapshots' colour scale of aspect ratios, the same in every one: a circle to the mass models' most
elongated ellipse."""


def _save(fig: Figure, path: Path) -> Path:
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=DPI)
    return path


def trajectories(case, results: dict, path: Path) -> Path:
    """Body 0's position (y; x for two-body cases), angle and ω against time for every engine in ``results``
    (label -> RunResult), with the residual against the core (engine − edem) below each."""
    position = "x" if len(case.bodies) > 1 else "y"
    names = [position, "angle", "omega"]
    fig = Figure(figsize=(13, 6.5), layout="constrained")
    axes = fig.subplots(2, 3, sharex="col", gridspec_kw={"height_ratios": [2, 1]})
    core = results["edem"].body_track(0) if "edem" in results else None
    for label, result in results.items():
        track = result.body_track(0)
        style = {"lw": 2.2, "color": "k"} if label == "edem" else {"lw": 1.2}
        for k, name in enumerate(names):
            axes[0, k].plot(track["t"], track[name], label=label, **style)
            if core is not None and label != "edem":
                span = core["t"] <= track["t"][-1]
                residual = np.interp(core["t"][span], track["t"], track[name]) - core[name][span]
                axes[1, k].plot(core["t"][span], residual, lw=1.0, label=label)
    for k, name in enumerate(names):
        axes[0, k].set_ylabel(QUANTITIES[name])
        axes[1, k].set_ylabel(f"{QUANTITIES[name].split(' ')[0]} − edem {QUANTITIES[name].split(' ')[1]}")
        axes[1, k].set_xlabel("t (s)")
        axes[1, k].axhline(0.0, color="k", lw=0.6)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(f"{case.name}: body 0")
    return _save(fig, path)


def energy(case, result, path: Path) -> Path:
    """The core's energy history: kinetic, potential and elastic energy, and the total's change."""
    e = result.energy
    fig = Figure(figsize=(9, 4), layout="constrained")
    ax = fig.subplots()
    for name in ("kinetic", "elastic"):
        ax.plot(e["t"], e[name], label=name, lw=1.2)
    ax.plot(e["t"], e["potential"] - e["potential"][0], label="potential − initial", lw=1.2)
    ax.plot(e["t"], e["total"] - e["total"][0], label="total − initial", lw=2.0, color="k")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("energy (J/m)")
    ax.set_title(f"{case.name}: the core's energy")
    ax.legend(fontsize=8)
    return _save(fig, path)


SNAPSHOTS = 4
"""How many times a mass model's snapshot shows, evenly spaced from the start to the end."""


def _draw_bodies(ax, case, states, a, b):
    bodies = PatchCollection([Ellipse((x, y), 2 * a[k], 2 * b[k], angle=np.degrees(angle))
                              for k, (x, y, angle) in enumerate(states)], cmap="viridis", clim=ASPECT_RANGE,
                             edgecolor="k", linewidth=0.3)
    bodies.set_array(np.maximum(a, b) / np.minimum(a, b))
    ax.add_collection(bodies)
    for wall in case.walls:
        (px, py), (nx, ny) = wall.point, wall.normal
        ax.axline((px, py), (px - ny, py + nx), color="k", lw=1.5)
    return bodies


def snapshot(case, result, path: Path) -> Path:
    """The configuration at :data:`SNAPSHOTS` times, start to end: every body as its ellipse (a circle when
    a = b), coloured by its aspect ratio, and the walls, on equal axes in metres, the same in every panel."""
    traj, n = result.trajectory, len(case.bodies)
    samples = len(traj["t"]) // n
    picks = np.unique(np.linspace(0, samples - 1, SNAPSHOTS).round().astype(int))
    frames = [np.column_stack([traj[k][s * n:(s + 1) * n] for k in ("x", "y", "angle")]) for s in picks]
    a, b = np.array([[body.shape.a, body.shape.b] for body in case.bodies]).T
    r = np.maximum(a, b)
    every = np.vstack(frames)
    x, y, rr = every[:, 0], every[:, 1], np.tile(r, len(frames))
    wx, wy = [w.point[0] for w in case.walls], [w.point[1] for w in case.walls]
    x0, x1 = min([(x - rr).min(), *wx]), max([(x + rr).max(), *wx])
    y0, y1 = min([(y - rr).min(), *wy]), max([(y + rr).max(), *wy])
    pad = 0.04 * max(x1 - x0, y1 - y0)
    ratio = (y1 - y0 + 2 * pad) / (x1 - x0 + 2 * pad)
    fig = Figure(figsize=(12, min(9.0, max(3.0, 6 * ratio + 1.0) * 2)), layout="constrained")
    axes = fig.subplots(2, (len(frames) + 1) // 2, squeeze=False).ravel()
    for ax, s, states in zip(axes, picks, frames, strict=False):
        bodies = _draw_bodies(ax, case, states, a, b)
        ax.set_xlim(x0 - pad, x1 + pad)
        ax.set_ylim(y0 - pad, y1 + pad)
        ax.set_aspect("equal")
        ax.set_title(f"t = {traj['t'][s * n]:.3g} s", fontsize=9)
        ax.tick_params(labelsize=7)
    fig.colorbar(bodies, ax=axes.tolist(), label="aspect ratio (major / minor axis)", shrink=0.6)
    fig.suptitle(f"{case.name}: the core's configuration at {len(frames)} times, {n} bodies (x, y in m)",
                 fontsize=10)
    return _save(fig, path)


def convergence(result, path: Path) -> Path:
    """|error| against resolution h on log-log axes: the measurements, the fitted C·h^p and the expected
    slope through the coarsest point."""
    fam = result.family
    rows = [r for r in result.rows if r["error"]]
    fig = Figure(figsize=(6.5, 4.5), layout="constrained")
    ax = fig.subplots()
    if rows:
        h = np.array([r["h"] for r in rows])
        err = np.array([r["error"] for r in rows])
        ax.loglog(h, err, "o", color="k", label="measured")
        for r in rows:
            ax.annotate(f"{r['value']:g}", (r["h"], r["error"]), textcoords="offset points", xytext=(4, 4),
                        fontsize=7)
        if result.order is not None:
            c = np.exp(np.polyfit(np.log(h), np.log(err), 1)[1])
            ax.loglog(h, c * h**result.order, "-", label=f"fitted: order {result.order:.2f}")
        k = np.argmax(h)
        ax.loglog(h, err[k] * (h / h[k]) ** fam.expected_order, "--",
                  label=f"expected: order {fam.expected_order:g}")
    unit = METRICS[fam.metric].unit
    ax.set_xlabel(f"h = {fam.spacing_label}")
    ax.set_ylabel(f"|{fam.metric} − reference| ({unit})")
    ax.set_title(fam.title, fontsize=10)
    ax.legend(fontsize=8)
    return _save(fig, path)


def tilt_sweep(curves: dict, points: dict, path: Path) -> Path:
    """Apparent restitution and post-impact spin against tilt: analytic curves at e and at YADE's e', and
    each engine's measurements (``points``: label -> {"tilt", metric: array})."""
    fig = Figure(figsize=(12, 4.5), layout="constrained")
    axes = fig.subplots(1, 2)
    for ax, metric, label in ((axes[0], "restitution", "vy+/v0 (1)"), (axes[1], "omega", "ω after (rad/s)")):
        ax.plot(curves["tilt"], curves[metric], "-", color="k", label="analytic (e)")
        ax.plot(curves["tilt"], curves[f"{metric}_translational"], ":", color="k",
                label="analytic (e', YADE's dashpot)")
        for engine, data in points.items():
            ax.plot(data["tilt"], data[f"impact1_{metric}"], "o", ms=5, label=engine, alpha=0.8)
        ax.set_xlabel("tilt (deg)")
        ax.set_ylabel(label)
        ax.axhline(0.0, color="grey", lw=0.5)
    axes[0].legend(fontsize=8)
    fig.suptitle("tilt sweep: a/b = 2 ellipse dropped on a frictionless floor, first impact")
    return _save(fig, path)


def frontier(points: list, path: Path) -> Path:
    """Error against CPU seconds per simulated second, log-log, one line per engine and case (drop: solid,
    collision: dashed), each point labelled with its knob's value; the thresholds as dotted lines."""
    fig = Figure(figsize=(8, 5.5), layout="constrained")
    ax = fig.subplots()
    colours = {}
    for (case, engine) in dict.fromkeys((p.case, p.engine) for p in points):
        runs = sorted((p for p in points if (p.case, p.engine) == (case, engine) and p.error and p.cost),
                      key=lambda p: p.cost)
        if not runs:
            continue
        colour = colours.setdefault(engine, f"C{len(colours)}")
        ax.loglog([p.cost for p in runs], [p.error for p in runs], "o-" if case == "drop" else "s--",
                  color=colour, label=f"{engine} ({case}, {runs[0].parameter})", ms=4, lw=1.2)
        for p in runs:
            ax.annotate(f"{p.value:g}", (p.cost, p.error), textcoords="offset points", xytext=(3, 3),
                        fontsize=6, color=colour)
    for t in THRESHOLDS:
        ax.axhline(t, color="grey", lw=0.6, ls=":")
        ax.annotate(f"{t:.0%}", (1.0, t), xycoords=("axes fraction", "data"), fontsize=7, color="grey",
                    ha="right", va="bottom")
    ax.set_xlabel("cost: CPU s per simulated s")
    ax.set_ylabel("error: post-impact velocities, energy norm, relative")
    ax.set_title("accuracy–cost frontier (lower left is better)", fontsize=10)
    ax.legend(fontsize=7)
    return _save(fig, path)


def silo(result, path: Path) -> Path:
    """Discharge rate W against D − k d (k of the 3/2 fit with the grains' density), log-log: each engine's
    and shape's runs with their standard errors, that fit and the free fit."""
    from .silo import DIAMETER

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
    return _save(fig, path)


def _curves_and_points(ax, curves: dict, points: dict, x: str, metric: str) -> None:
    """``metric`` against ``x``: each reference's curve (rigid theory solid, the others dashed) and each
    engine's measurements as open markers."""
    for k, (name, curve) in enumerate(curves.items()):
        ax.plot(curve[x], curve[metric], "-" if "rigid" in name else "--", color=f"C{k}", lw=1.4, label=name)
    for k, (engine, data) in enumerate(points.items()):
        ax.plot(data[x], data[metric], "osd^v"[k % 5], ms=6, mfc="none", label=engine)


def chung_ooi_oblique(curves: dict, points: dict, path: Path) -> Path:
    """Chung & Ooi's normalised plots for a disc on a wall: the recoil Ψ2 and the spin Ω against the
    incidence Ψ1, rigid theory and the ODE as curves (``curves``: label -> {"psi1", "psi2", "spin_norm"}),
    each engine's measurements as markers (``points``: engine -> {"psi1", "psi2", "spin_norm"})."""
    fig = Figure(figsize=(12, 4.8), layout="constrained")
    axes = fig.subplots(1, 2)
    for ax, metric, label in ((axes[0], "psi2", "normalised recoil Ψ2 = 2u_t⁺/(μ(1+e)|u_n⁻|)"),
                              (axes[1], "spin_norm", "normalised spin Ω = −ω⁺R/(μ(1+e)|u_n⁻|)")):
        _curves_and_points(ax, curves, points, "psi1", metric)
        ax.axvline(6.0, color="grey", lw=0.6, ls=":")
        ax.set_xlim(0.0, 15.0)
        ax.set_xlabel("normalised incidence Ψ1 = 2u_t⁻/(μ(1+e)|u_n⁻|) (Test 4's steepest angles beyond)")
        ax.set_ylabel(label)
        ax.axhline(0.0, color="grey", lw=0.5)
    axes[0].legend(fontsize=7)
    fig.suptitle("Chung & Ooi Tests 4–6 (discs on a wall): rigid sliding for Ψ1 > 6 (dotted)")
    return _save(fig, path)


def chung_ooi_test4(curves: dict, points: dict, limit_deg: float, path: Path) -> Path:
    """Test 4 as Chung & Ooi plot it: tangential restitution, spin and recoil angle against the incidence θ
    (degrees from the normal); curves and markers as in :func:`chung_ooi_oblique`, keyed "theta"."""
    fig = Figure(figsize=(14, 4.5), layout="constrained")
    axes = fig.subplots(1, 3)
    for ax, metric, label in ((axes[0], "e_t", "tangential restitution u_t⁺/u_t⁻"),
                              (axes[1], "omega", "ω after (rad/s)"),
                              (axes[2], "recoil_deg", "recoil angle atan(u_t⁺/u_n⁺) (deg)")):
        _curves_and_points(ax, curves, points, "theta", metric)
        ax.axvline(limit_deg, color="grey", lw=0.6, ls=":")
        ax.set_xlabel("incidence θ from the normal (deg)")
        ax.set_ylabel(label)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"Chung & Ooi Test 4: alumina disc at 3.9 m/s, μ = 0.092, e = 0.98; rigid sliding above "
                 f"{limit_deg:.1f}° (dotted)")
    return _save(fig, path)


def chung_ooi_restitution(curve: dict, points: dict, path: Path) -> Path:
    """Test 3: the rebound −v⁺/v⁻ and the contact duration (over the elastic one) against the restitution e,
    the closed form as the curve (``curve``: {"e", "rebound", "duration"}), the engines as markers."""
    fig = Figure(figsize=(11, 4.2), layout="constrained")
    axes = fig.subplots(1, 2)
    for ax, metric, label in ((axes[0], "rebound", "rebound −v⁺/v⁻ (1)"),
                              (axes[1], "duration", "contact duration / elastic T_c (1)")):
        ax.plot(curve["e"], curve[metric], "-", color="k", lw=1.2, label="closed form")
        for k, (engine, data) in enumerate(points.items()):
            ax.plot(data["e"], data[metric], "osd^v"[k % 5], ms=6, mfc="none", label=engine)
        ax.set_xlabel("restitution e (the case's)")
        ax.set_ylabel(label)
    axes[0].legend(fontsize=8)
    fig.suptitle("Chung & Ooi Test 3: normal impact on a wall, restitution sweep (force-clipped dashpot)")
    return _save(fig, path)
