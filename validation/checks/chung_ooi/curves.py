"""The Chung & Ooi suite's curves: the theory over a fine sweep of each test's variable (Ψ1, θ, e), drawn
behind the engines' points, and those points from a run's measurements."""

from __future__ import annotations

import math

import numpy as np

from .cases import MATERIALS, TEST4, stiffness, wall_case
from .measure import normals, recoil_deg
from .theory import contact_ode, normal_closed_form, rigid_impact

CURVE_PSI = tuple(np.linspace(0.25, 14.0, 28))
CURVE_THETA = tuple(np.linspace(1.0, 85.0, 43))
CURVE_E = tuple(np.linspace(0.05, 1.0, 39))


def _wall_metrics(case) -> dict[str, dict]:
    """ODE and rigid theory's metrics of a wall case (no stepping)."""
    pre = [(*case.bodies[0].velocity, case.bodies[0].spin)]
    return {"ODE": normals(case, pre, contact_ode(case, rtol=1e-9)["post"]),
            "rigid theory": normals(case, pre, rigid_impact(case)["post"])}



def oblique_curves() -> dict:
    """Ψ2 and Ω against Ψ1: rigid theory (the same in these units for every μ and e) and the ODE at Test 4's
    and Test 5's μ and e."""
    out = {}
    for label, (mu, e, mat, R, vn) in {"Test 4 (μ 0.092, e 0.98)": (0.092, 0.98, "Al oxide", 2.5e-3, 3.0),
                                       "Test 5 (μ 0.4, e 0.5)": (0.4, 0.5, "Al alloy", 0.1, 0.2)}.items():
        rows = []
        for psi in CURVE_PSI:
            case = wall_case("curve", mat, R, psi * mu * (1 + e) * vn / 2, vn, e, mu, finish=False)
            rows.append((psi, _wall_metrics(case)))
        for source in ("ODE", "rigid theory"):
            if source == "rigid theory" and out.get("rigid theory"):
                continue
            name = "rigid theory" if source == "rigid theory" else f"ODE, {label}"
            out[name] = {"psi1": np.array([r[0] for r in rows]),
                         **{k: np.array([r[1][source][k] for r in rows]) for k in ("psi2", "spin_norm")}}
    return out


def test4_curves() -> dict:
    """e_t, ω and the recoil angle against θ at Test 4's inputs: rigid theory and the ODE."""
    t4 = TEST4
    data = {"ODE": [], "rigid theory": []}
    for deg in CURVE_THETA:
        th = math.radians(deg)
        case = wall_case("curve", t4["material"], t4["R"], t4["V"] * math.sin(th), t4["V"] * math.cos(th),
                         t4["e"], t4["mu"], finish=False)
        for source, m in _wall_metrics(case).items():
            data[source].append({"theta": deg, "e_t": m["e_t"], "omega": m["omega"],
                                 "recoil_deg": recoil_deg(m, case)})
    return {k: {key: np.array([r[key] for r in v]) for key in v[0]} for k, v in data.items()}


def restitution_curve() -> dict:
    """Test 3's closed form: the rebound and the duration over the elastic T_c against e."""
    t4 = TEST4
    m = MATERIALS[t4["material"]].rho * math.pi * t4["R"] ** 2
    k = stiffness(MATERIALS[t4["material"]])
    elastic = normal_closed_form(m, k, 1.0, t4["V"])["duration"]
    rows = [normal_closed_form(m, k, e, t4["V"]) for e in CURVE_E]
    return {"e": np.array(CURVE_E), "rebound": np.array([r["rebound"] for r in rows]),
            "duration": np.array([r["duration"] / elastic for r in rows]), "elastic": elastic}


PLOTTED = ("psi2", "spin_norm", "e_t", "omega", "recoil_deg", "rebound", "duration")


def measured_points(suite, tests: tuple[int, ...], key: str, x) -> dict:
    """engine -> {key: …, metric: …} of the suite's points in ``tests`` (NaN where a run shows no value);
    ``x(point)`` the abscissa."""
    out = {}
    for p in suite.points:
        if p.test not in tests:
            continue
        for engine in suite.engines:
            got = suite.measured.get((p.case.name, engine))
            if not got:
                continue
            row = out.setdefault(engine, {})
            values = dict(got)
            if "psi2" in got:
                values["recoil_deg"] = recoil_deg(got, p.case)
            row.setdefault(key, []).append(x(p))
            for name in PLOTTED:
                row.setdefault(name, []).append(values.get(name, math.nan))
    return {e: {k: np.array(v, dtype=float) for k, v in d.items()} for e, d in out.items()}
