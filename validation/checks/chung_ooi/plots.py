"""The Chung & Ooi suite's figures: the normalised oblique impacts (Tests 4–6), Test 4 against the incidence,
and Test 3's restitution sweep, each with the theory's curves and the engines' points."""

from __future__ import annotations

from matplotlib.figure import Figure

from ...plots import save


def _curves_and_points(ax, curves: dict, points: dict, x: str, metric: str) -> None:
    """``metric`` against ``x``: each reference's curve (rigid theory solid, the others dashed) and each
    engine's measurements as open markers."""
    for k, (name, curve) in enumerate(curves.items()):
        ax.plot(curve[x], curve[metric], "-" if "rigid" in name else "--", color=f"C{k}", lw=1.4, label=name)
    for k, (engine, data) in enumerate(points.items()):
        ax.plot(data[x], data[metric], "osd^v"[k % 5], ms=6, mfc="none", label=engine)


def oblique(curves: dict, points: dict, path):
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
    return save(fig, path)


def test4(curves: dict, points: dict, limit_deg: float, path):
    """Test 4 as Chung & Ooi plot it: tangential restitution, spin and recoil angle against the incidence θ
    (degrees from the normal); curves and markers as in :func:`oblique`, keyed "theta"."""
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
    return save(fig, path)


def restitution(curve: dict, points: dict, path):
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
    return save(fig, path)
