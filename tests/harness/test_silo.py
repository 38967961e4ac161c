"""The silo family's set-up and measurement (validation/checks/silo/): Mankoc's rules hold for every silo, the
discharge rate and the fits recover a known law from synthetic outflow records, and a clog is detected."""

import math

import numpy as np
import pytest

from edem_validation.checks.silo import cases, discharge


@pytest.mark.parametrize("d_over", cases.WIDTHS)
def test_every_silo_keeps_mankocs_rules(d_over):
    """Width ≥ 2.5 D and ≥ D + 30 d, fill ≥ 1.2 widths, the orifice D wide between the two bottom
    segments, the reinsertion band above the fill and the sink below the orifice."""
    case = cases.silo_case(cases.Silo("circle", d_over))
    d = cases.DIAMETER
    width = case.walls[1].point[0]
    left, right = case.walls[2], case.walls[3]
    fill = max(b.position[1] for b in case.bodies)
    sink = case.sinks[0]
    print(f"D = {d_over} d: width {width / d:.1f} d, fill {fill / width:.2f} widths, {len(case.bodies)} "
          f"grains, orifice {(right.point[0] - left.end[0]) / d:.2f} d, dt {case.dt:.3g} s")
    assert width >= 2.5 * d_over * d and width >= (d_over + 30) * d
    assert fill >= 1.2 * width
    assert right.point[0] - left.end[0] == pytest.approx(d_over * d)
    assert sink.region[3] < 0.0 and sink.reinsert_region[1] > fill


def synthetic(rate_grains: float, duration: float, mass: float, seed: int = 1) -> np.ndarray:
    """A Poisson outflow record of ``rate_grains`` per second."""
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.exponential(1.0 / rate_grains, int(3 * rate_grains * duration)))
    t = t[t < duration]
    return np.column_stack([t, np.arange(len(t)) % 7, np.full(len(t), mass)])


def test_discharge_recovers_a_known_rate_and_detects_a_clog():
    """A Poisson record at 1000 grains/s of 0.03 kg: W = 30 kg/s within 3 standard errors, the standard
    error that of Poisson counts (√(N)/T·m within 40 %); the same record cut 0.2 s before the end clogs."""
    duration = cases.TRANSIENT + 0.5
    rows = synthetic(1000.0, duration, 0.03)
    got = discharge.discharge(rows, duration)
    poisson = math.sqrt(1000.0 * 0.5) / 0.5 * 0.03
    print(f"W {got.rate:.4g} ± {got.se:.3g} (Poisson {poisson:.3g}), exits {got.exits}, "
          f"clogged {got.clogged}")
    assert abs(got.rate - 30.0) < 3 * got.se and got.se == pytest.approx(poisson, rel=0.4)
    assert not got.clogged
    assert discharge.discharge(rows[rows[:, 0] < duration - 0.2], duration).clogged


def test_fits_recover_beverloo_parameters_from_synthetic_rates():
    """Rates from W = C ρ √g (D − k d)^{3/2} with C = 1.3, k = 1.8 and 2 % noise: the free fit's n within
    3 of its standard errors of 3/2, the 3/2 fit's C and k within 3 of theirs of the truth."""
    rng = np.random.default_rng(3)
    x = np.array(cases.WIDTHS, dtype=float)
    rho = 2000.0
    exact = 1.3 * rho * math.sqrt(9.81) * (cases.DIAMETER * (x - 1.8)) ** 1.5
    se = 0.02 * exact
    w = exact + se * rng.standard_normal(len(x))
    (_, k_free, n), (_, sk_free, sn) = discharge.fit_free(x, w, se)
    (c, k), (sc, sk) = discharge.fit_beverloo(x, w, se, rho)
    print(f"free: n = {n:.3f} ± {sn:.3f}, k = {k_free:.2f} ± {sk_free:.2f}; 3/2: C = {c:.3f} ± {sc:.3f}, "
          f"k = {k:.2f} ± {sk:.2f}")
    assert abs(n - 1.5) < 3 * sn and abs(c - 1.3) < 3 * sc and abs(k - 1.8) < 3 * sk
    assert sn < 0.15 and sc < 0.1


@pytest.mark.parametrize("exponent, status", [(1.5, "pass"), (2.5, "fail")])
def test_the_exponent_check_fails_a_wrong_law(exponent, status):
    """The family's evaluation on synthetic outflow records whose rate follows 300 (D/d − 2)^exponent
    grains/s: a 3/2 law passes the exponent check, a 5/2 law (Beverloo's 3D exponent) fails it. (At the
    measured rates, 60 (D/d − 2)^1.5, the free exponent scatters by 0.18 over 20 seeds about 1.46: as much
    as the check's ±0.15, docs/limitations.md; five times the grains halve that.)"""
    from types import SimpleNamespace

    runs, outcomes = [], {}
    for k, d_over in enumerate(cases.WIDTHS):
        s = cases.Silo("circle", d_over)
        case = cases.silo_case(s)
        rows = synthetic(300.0 * (d_over - 2.0) ** exponent, s.duration, 0.03, seed=k)
        runs.append((s, case, "edem"))
        outcomes[(case.name, "edem")] = SimpleNamespace(status="ok", result=SimpleNamespace(outflow=rows),
                                                       message="")
    result = discharge.evaluate(runs, outcomes)
    row = next(r for r in result.rows if r.metric.startswith("Beverloo exponent"))
    print(f"law ^{exponent}: {row.status}: {row.message}")
    assert row.status == status
