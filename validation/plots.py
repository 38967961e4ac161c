"""The figures several checks draw (matplotlib, Agg, PNG): trajectory overlays with residuals and energy
histories; and :func:`save`, with which every check's figures are written. Each function writes one file and
returns its path; none touches pyplot's global state."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

DPI = 80
QUANTITIES = {"x": "x (m)", "y": "y (m)", "angle": "angle (rad)", "omega": "ω (rad/s)"}


def save(fig: Figure, path: Path) -> Path:
    """Write ``fig`` to ``path`` (PNG at DPI); the path."""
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
    return save(fig, path)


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
    return save(fig, path)


def energy_image(doc, case, result, folder: Path) -> None:
    """The core's energy history of ``case`` in ``doc`` (its figure in ``folder``), when its run recorded
    one."""
    if result.energy is not None:
        doc.img(energy(case, result, folder / f"{case.name}_energy.png"), f"{case.name} energy")
