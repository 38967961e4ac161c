"""The mass models' ensembles (validation/checks/ensembles.py): the statistics on numbers with known answers,
the seeded cases (distinct, valid, without overlaps, the same in every engine), and the check's rows from
synthetic outcomes. No real ensemble runs here: one seed of the ellipses costs about 40 s in yade-levelset
(`edem validate` runs them)."""

import argparse
import math

import numpy as np
import pytest

from edem._case import bounding_circle_pairs, load_case
from edem._geometry import pair_geometry, wall_geometry
from edem_validation.catalog import CASES_DIR
from edem_validation.checks import ensembles
from edem_validation.command import plan_run
from edem_validation.make_mass_cases import ENSEMBLE_BODIES, ENSEMBLE_SEEDS, ensemble_case
from edem_validation.options import add_validate_arguments
from edem_validation.runner import Outcome

MODELS = ("pour_circles", "pour_ellipses", "collapse_circles", "collapse_ellipses")


def test_mean_and_standard_error():
    mean, se = ensembles.mean_se([1.0, 2.0, 3.0, 4.0, 5.0])
    assert mean == 3.0 and se == pytest.approx(math.sqrt(2.5 / 5.0), rel=1e-15)
    assert ensembles.mean_se([2.0, 2.0, 2.0]) == (2.0, 0.0)


@pytest.mark.parametrize(("shift", "holds"), [(2.9, True), (-2.9, True), (3.1, False), (-3.1, False)])
def test_agreement_within_three_combined_standard_errors(shift, holds):
    core = np.array([1.0, 2.0, 3.0, 4.0, 5.0])  # se √0.5 each: combined 1
    agree, diff, combined = ensembles.agreement(core, core + shift)
    assert combined == pytest.approx(1.0, rel=1e-15) and diff == pytest.approx(shift, rel=1e-15)
    assert agree is holds


def _mass_cases():
    return [load_case(CASES_DIR / f"{name}.toml") for name in MODELS]


def test_plan_takes_each_shape_to_its_reference_when_it_runs():
    both = ensembles.plan(_mass_cases(), {"edem", "yade-circle", "yade-levelset"})
    assert [(e.model, e.reference) for e in both] == [
        ("pour_circles", "yade-circle"), ("pour_ellipses", f"yade-levelset:{ensembles.RESOLUTION}"),
        ("collapse_circles", "yade-circle"), ("collapse_ellipses", f"yade-levelset:{ensembles.RESOLUTION}")]
    assert [e.model for e in ensembles.plan(_mass_cases(), {"edem", "yade-circle"})] == [
        "pour_circles", "collapse_circles"]
    gas = load_case(CASES_DIR / "gas_ellipses.toml")
    assert ensembles.plan([gas], {"edem", "yade-circle", "yade-levelset"}) == []


def test_the_same_seeds_in_every_engine():
    plan = ensembles.plan(_mass_cases(), {"edem", "yade-circle", "yade-levelset"})
    jobs = ensembles.jobs(plan)
    assert len(jobs) == 2 * len(ENSEMBLE_SEEDS) * len(plan) and len(ENSEMBLE_SEEDS) >= 5
    for ens in plan:
        for engine in ens.engines:
            assert [j.case for j in jobs if j.engine == engine and j.case in ens.cases] == list(ens.cases)
    assert len({j.key for j in jobs}) == len(jobs)
    levelset = [j.spec.startswith("yade-levelset") for j in jobs]
    assert levelset == sorted(levelset, reverse=True) and sum(levelset) == 2 * len(ENSEMBLE_SEEDS)  # first


def _plan(tmp_path, *argv):
    parser = argparse.ArgumentParser()
    add_validate_arguments(parser)
    return plan_run(parser.parse_args([*argv, "--out", str(tmp_path / "report")]))


def _ensembles(plan) -> list:
    return next(p for check, p in plan.planned if check.name == "ensembles").data


def test_validate_runs_the_ensembles_except_in_quick(tmp_path):
    plan = _plan(tmp_path, "--cases", "pour_circles", "--engines", "edem,yade-circle")
    assert [e.model for e in _ensembles(plan)] == ["pour_circles"]
    assert sum("@seed" in j.case.name for j in plan.jobs) == 2 * len(ENSEMBLE_SEEDS)
    assert plan.jobs[0].case.name.startswith("pour_circles@seed")  # before the mass model itself
    quick = _plan(tmp_path, "--quick")
    assert _ensembles(quick) == [] and not any("@seed" in j.case.name for j in quick.jobs)


@pytest.mark.parametrize("model", MODELS)
def test_seeded_cases_are_distinct_valid_and_free_of_overlaps(model):
    kind, shape = model.split("_")[0], model.split("_")[1].removesuffix("s")
    base = load_case(CASES_DIR / f"{model}.toml")
    cases = [ensemble_case(kind, shape, seed) for seed in ENSEMBLE_SEEDS]
    assert len({c.name for c in cases}) == len(cases)
    starts = [tuple((b.position, b.shape.a, b.shape.b, b.angle) for b in c.bodies) for c in cases]
    assert len(set(starts)) == len(cases)  # distinct seeds, distinct cases
    assert ensemble_case(kind, shape, ENSEMBLE_SEEDS[0]).bodies == cases[0].bodies  # deterministic
    for case in cases:
        assert len(case.bodies) == ENSEMBLE_BODIES >= 100
        assert {b.shape.kind for b in case.bodies} == {shape}
        assert case.contact == base.contact and case.walls[:2] == base.walls[:2]
        assert all(b.velocity == (0.0, 0.0) and b.spin == 0.0 for b in case.bodies)
        for i, j in bounding_circle_pairs(case.bodies):
            bi, bj = case.bodies[i], case.bodies[j]
            assert pair_geometry(bi.position, bi.angle, bi.shape.a, bi.shape.b, bj.position, bj.angle,
                                 bj.shape.a, bj.shape.b) is None, (case.name, i, j)
        for body in case.bodies:
            for wall in case.walls:
                assert not wall_geometry(body.shape.code, body.shape.a, body.shape.b, body.position,
                                         body.angle, wall.point, wall.normal)


class _Result:
    def __init__(self, value):
        self.value = value


def test_comparison_rows_from_synthetic_outcomes(monkeypatch):
    (ens,) = ensembles.plan([load_case(CASES_DIR / "pour_circles.toml")], {"edem", "yade-circle"})
    offset = {"edem": 0.0, "yade-circle": 0.001}

    def metrics(case, result):
        return [{"metric": m, "unit": "1", "value": result.value} for m in ensembles.METRICS["pour"]]

    monkeypatch.setattr(ensembles, "mass_model_metrics", metrics)
    outcomes = {(c.name, e): Outcome(None, "ok", _Result(0.8 + 0.01 * k + offset[e]))
                for e in ens.engines for k, c in enumerate(ens.cases)}
    rows = [c.row for c in ensembles.compare([ens], outcomes)]
    assert [r.metric for r in rows] == list(ensembles.METRICS["pour"])
    first = rows[0]
    assert first.status == "pass" and first.engine == "yade-circle"
    assert first.value == pytest.approx(0.821) and first.expected == pytest.approx(0.82)
    assert "core 0.82 ± 0.0071, yade-circle 0.821 ± 0.0071 (5 seeds each)" in first.message
    key = (ens.cases[2].name, "yade-circle")
    outcomes[key] = Outcome(None, "error", None, "EngineFailure: boom")
    rows = [c.row for c in ensembles.compare([ens], outcomes)]
    assert all(r.status == "error" and "boom" in r.message and r.value is None for r in rows)
