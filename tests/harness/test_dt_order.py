"""The core's time step is second order in dt through a contact: the convergence check's own family
(edem_validation.checks.convergence), measured here on three poses (the step itself: tests/core/)."""

import pytest

from edem._case import load_case
from tests.conftest import ROOT


@pytest.mark.parametrize("body", ["circle", "untilted", "tilted"])
def test_damped_contact_is_second_order_in_dt(body):
    """validation's edem-dt families (e = 0.8 on a frictionless floor, gravity off, dt = T_c/s, s = 10 … 200
    against T_c/2000) on its a/b = 2 ellipse at 30° ("tilted", turning in contact), at 0° and on the
    equal-area circle: the worst first-impact restitution error over 16 placements on the step grid (where
    the contact starts × the fraction of a step it lasts) falls as dt², fitted order ≥ 1.8. Measured: circle
    2.00, untilted 1.99, tilted 2.05 (1.00 with the dashpot on the half-step velocity). The tilted pose's
    single runs (one placement per dt, as the family ran before) fit 1.09: its start and end errors cancel or
    add with the fraction of a step the contact lasts, which drifts with dt, so one placement per dt
    samples between 0 and the bound; that is pinned below."""
    from edem import run_engine
    from edem_validation import derived, metrics
    from edem_validation.checks import convergence as families

    family = next(f for f in families.FAMILIES if f.name == "edem-dt-turning")  # the seed as it is given
    seed = load_case(ROOT / "validation" / "cases" / f"{family.case}.toml")
    seed = {"circle": derived.equal_area_circles(seed), "untilted": derived.tilted(seed, 0.0),
            "tilted": seed}[body]
    _, members = family.jobs(seed)

    def value(case):
        return metrics.extract(case, run_engine("edem", case), family.groups)[family.metric]

    measured = {v: [value(c) for c in family.placements(case)] for v, _, case in members}
    reference = measured[family.reference_value][0]
    result = families.evaluate_family(family, {v: ("ok", measured[v]) for v in family.values}, reference,
                                      "T_c/2000")
    single = families.evaluate_family(family, {v: ("ok", measured[v][:1]) for v in family.values}, reference,
                                      "T_c/2000")
    print(f"{body}: worst of {len(measured[family.values[0]])} placements: {result.message}")
    print(f"{body}: one placement per dt: fitted order {single.order:.2f}")
    for row, one in zip(result.rows, single.rows, strict=True):
        print(f"T_c/{row['value']}: worst error {row['error']:.2e} ({row['error'] * row['value'] ** 2:.3f} "
              f"(dt/T_c)^2), the member's own {one['error']:.2e}")
    assert result.order >= 1.8 and result.status == "pass"
    assert all(row["error"] * row["value"] ** 2 < 0.35 for row in result.rows)  # the bound's (dt/T_c)² factor
    if body == "tilted":
        assert single.order < 1.5
