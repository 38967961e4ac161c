"""Energy of an elastic, frictionless gas of ellipses: the chord normal of two overlapping
ellipses does not derive from a potential, so velocity Verlet need not conserve energy over many
collisions. Measured here: 48 ellipses (a/b 1.2–2.5) packed at random angles with random velocities, no
walls, no gravity, e = 1, μ = 0, 10⁵ steps at dt = T_c/25, T_c/50 (the default) and T_c/100
(docs/limitations.md, "The model")."""

import math

import numpy as np
import pytest

from edem._case import case_from_dict
from edem._compiled import run_compiled
from edem._timestep import contact_time

STEPS = 100_000


def gas_case(steps_per_contact: float) -> dict:
    rng = np.random.default_rng(11)
    bodies = []
    for k in range(48):
        ratio = rng.uniform(1.2, 2.5)
        r = rng.uniform(0.008, 0.012)
        bodies.append({"shape": "ellipse", "a": r * math.sqrt(ratio), "b": r / math.sqrt(ratio),
                       "density": 2650.0, "position": [0.036 * (k % 8), 0.036 * (k // 8)],
                       "angle": float(rng.uniform(0.0, 180.0)), "velocity": list(rng.normal(0.0, 0.5, 2)),
                       "spin": float(rng.normal(0.0, 20.0))})
    data = {"name": "elastic_gas", "duration": 1.0, "gravity": [0.0, 0.0],
            "contact": {"stiffness": 1e6, "restitution": 1.0}, "bodies": bodies}
    dt = contact_time(case_from_dict(data)) / steps_per_contact
    data.update(dt=dt, duration=STEPS * dt, output_interval=STEPS * dt / 100)
    return data


@pytest.fixture(scope="module")
def drifts():
    out = {}
    for n in (25, 50, 100):
        result = run_compiled(case_from_dict(gas_case(n)))
        total = result.energy["total"]
        impacts = len(result.impacts)
        out[n] = (float(np.abs(total - total[0]).max() / total[0]), float((total[-1] - total[0]) / total[0]),
                  impacts)
        print(f"dt = T_c/{n}: {impacts} impacts, worst |ΔE|/E0 {out[n][0]:.2e}, "
              f"end {out[n][1]:+.2e}")
    return out


def test_elastic_gas_energy_drift_is_the_force_laws_not_the_integrators(drifts):
    """Measured: about 140 impacts, the energy 0.35–0.37 % lower at the end, worst 0.38–0.45 %, at
    all three dt alike: the loss is converged in dt (the chord normal's work over a collision is not zero:
    ≈ −2.6e-5 of the energy per collision), not an integration error, which would scale with dt²."""
    worsts = [worst for worst, _, _ in drifts.values()]
    for worst, end, impacts in drifts.values():
        assert impacts > 100  # many collisions, not a free flight
        assert worst < 6e-3 and -6e-3 < end < 0.0
    assert max(worsts) < 1.3 * min(worsts)  # independent of dt (a dt² error would differ 16-fold)
