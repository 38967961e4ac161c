"""Tolerance checks and the tolerances file: relative and absolute parts, zero references, bias, scale,
the most specific entry, and every way the file can be wrong."""

import math
from types import SimpleNamespace

import pytest

from edem._errors import CaseError
from edem_validation.command import plan_run
from edem_validation.compare import Tolerance, ToleranceTable, judge, load_tolerances, within
from edem_validation.options import add_validate_arguments


def entry(**kw):
    base = {"cases": "*", "metric": "*", "engines": "*", "rtol": 0.0, "atol": 0.0, "reason": "test"}
    return Tolerance(**(base | kw))


@pytest.mark.parametrize("value, ref, rtol, atol, ok", [
    (10.5, 10.0, 0.05, 0.0, True),      # relative: |0.5| <= 0.05 * 10
    (10.6, 10.0, 0.05, 0.0, False),
    (-10.5, -10.0, 0.05, 0.0, True),    # relative to |ref|
    (1e-10, 0.0, 0.5, 0.0, False),      # a zero reference: a relative tolerance alone never passes
    (1e-10, 0.0, 0.5, 1e-9, True),      # ... the absolute floor does
    (0.0, 0.0, 0.0, 0.0, True),
    (1.0 + 5e-10, 1.0, 0.0, 1e-9, True),
    (math.nan, 1.0, 1.0, 1.0, False),   # not finite: never within
    (1.0, math.inf, 1.0, 1.0, False),
])
def test_within(value, ref, rtol, atol, ok):
    print(f"value {value}, ref {ref}, rtol {rtol}, atol {atol}: {within(value, ref, rtol, atol)}")
    assert within(value, ref, rtol, atol) is ok


def test_within_scale_and_bias():
    assert within(10.5, 10.0, 0.05, 0.0, scale=1.0)
    assert not within(10.5, 10.0, 0.05, 0.0, scale=0.5)   # tightened to failure
    assert within(10.5, 10.0, 0.05, 0.0, scale=2.0)
    assert within(6.2, 10.0, 0.03, 0.0, bias=-0.4)        # 6.2 is within 0.3 of 10 * (1 - 0.4)
    assert not within(6.2, 10.0, 0.03, 0.0)
    assert not within(6.2, 10.0, 0.01, 0.0, bias=-0.4)


def test_judge_statuses():
    assert judge(10.4, 10.0, entry(rtol=0.05)) == "pass"
    assert judge(10.6, 10.0, entry(rtol=0.05)) == "fail"
    assert judge(6.1, 10.0, entry(rtol=0.02, bias=-0.4)) == "explained"
    assert judge(99.0, 10.0, entry(status="info")) == "info"
    assert judge(10.4, 10.0, entry(rtol=0.05), scale=1e-3) == "fail"


def test_most_specific_entry_wins():
    table = ToleranceTable([
        entry(rtol=0.1, index=0),
        entry(cases="drop_*", rtol=0.2, index=1),
        entry(cases="drop_*", metric="impact1_vx", rtol=0.3, index=2),
        entry(cases="drop_ar20_mu00", rtol=0.4, index=3),
        entry(engines="pymunk*", rtol=0.5, index=4),
        entry(engines="edem", rtol=0.6, index=5),
    ], "t.toml")
    assert table.lookup("collide_headon", "body0_vx", "yade-circle").index == 0
    assert table.lookup("drop_ar15_mu00", "impact1_vy", "yade-circle").index == 1
    assert table.lookup("drop_ar15_mu00", "impact1_vx", "yade-circle").index == 2
    assert table.lookup("drop_ar20_mu00", "impact1_vx", "yade-circle").index == 3  # exact case beats metric
    assert table.lookup("drop_ar20_mu00", "impact1_vx", "pymunk:64").index == 3   # ... and an engine glob
    assert table.lookup("drop_ar20_mu00", "impact1_vx", "edem").index == 5        # an exact engine beats all


def test_lookup_errors_name_the_file():
    table = ToleranceTable([entry(cases="drop_*", index=0), entry(cases="drop_?r*", index=1)], "t.toml")
    with pytest.raises(CaseError, match=r"t\.toml: tolerance: no entry for case 'collide_headon'"):
        table.lookup("collide_headon", "body0_vx", "edem")
    tie = ToleranceTable([entry(cases="a*", index=0), entry(cases="*a", index=1)], "t.toml")
    with pytest.raises(CaseError, match=r"tolerance\[0\] and tolerance\[1\]: equally specific"):
        tie.lookup("aa", "m", "e")


GOOD = 'cases = "*"\nmetric = "*"\nengines = "*"\nrtol = 0.1\natol = 0.0\nreason = "r"\n'


@pytest.mark.parametrize("text, field", [
    ("[[tolerance]]\n" + GOOD.replace('reason = "r"\n', ""), "tolerance[0].reason"),
    ("[[tolerance]]\n" + GOOD.replace("atol = 0.0\n", ""), "tolerance[0].atol"),
    ("[[tolerance]]\n" + GOOD.replace("rtol = 0.1", "rtol = -0.1"), "tolerance[0].rtol"),
    ("[[tolerance]]\n" + GOOD.replace("rtol = 0.1", 'rtol = "big"'), "tolerance[0].rtol"),
    ("[[tolerance]]\n" + GOOD.replace("rtol = 0.1", "rtol = nan"), "tolerance[0].rtol"),
    ("[[tolerance]]\n" + GOOD + "colour = 1\n", "tolerance[0].colour"),
    ("[[tolerance]]\n" + GOOD + 'status = "maybe"\n', "tolerance[0].status"),
    ("[[tolerance]]\n" + GOOD + 'reference = "oracle"\n', "tolerance[0].reference"),
    ("[[tolerance]]\n" + GOOD.replace('metric = "*"', 'metric = ""'), "tolerance[0].metric"),
    ("[other]\nx = 1\n", "other"),
    ("", "tolerance"),
    ("[[tolerance]\n", "file"),
])
def test_bad_tolerance_files(tmp_path, text, field):
    path = tmp_path / "tolerances.toml"
    path.write_text(text)
    with pytest.raises(CaseError) as info:
        load_tolerances(path)
    print(info.value)
    assert str(info.value).startswith(f"{path}: {field}")


def test_info_entries_need_no_tolerances(tmp_path):
    path = tmp_path / "tolerances.toml"
    path.write_text('[[tolerance]]\ncases = "*"\nmetric = "*"\nengines = "*"\nstatus = "info"\n'
                    'reason = "r"\n')
    assert load_tolerances(path).entries[0].status == "info"


def full_args(**kw):
    import argparse

    p = argparse.ArgumentParser()
    add_validate_arguments(p)
    args = p.parse_args([])
    for k, v in kw.items():
        setattr(args, k, v)
    return args


def case_checks(plan) -> list[tuple]:
    """(case, metric, engine) of every check of the case tables in ``plan``."""
    return next(p for check, p in plan.planned if check.name == "case_tables").data["checks"]


def test_shipped_tolerances_cover_every_check(tmp_path):
    """The full run's plan looks every (case, metric, engine) up: a gap or a tie would raise here."""
    plan = plan_run(full_args(out=str(tmp_path / "r")))
    rows, tolerances = case_checks(plan), plan.context.tolerances
    print(f"{len(rows)} checks, {len(plan.jobs)} runs, {len(tolerances.entries)} entries")
    used = {tolerances.lookup(*row).index for row in rows}
    unused = [e for e in tolerances.entries if e.index not in used]
    assert not unused, f"entries that match no check: {[(e.cases, e.metric, e.engines) for e in unused]}"


def test_every_zero_reference_has_an_absolute_floor(tmp_path):
    """Metrics whose reference can be 0 (frictionless vx, central-impact spins, drifts) have an atol."""
    plan = plan_run(full_args(out=str(tmp_path / "r")))
    zero_able = ("impact1_vx", "body0_vy", "body1_vy", "body0_omega", "body1_omega", "impact1_omega",
                 "momentum_drift", "angular_momentum_drift", "rest_angle")
    for case, metric, engine in case_checks(plan):
        tol = plan.context.tolerances.lookup(case, metric, engine)
        if metric in zero_able and not tol.status:
            assert tol.atol > 0, (case, metric, engine, tol)


def test_plan_is_side_effect_free(tmp_path):
    plan_run(SimpleNamespace(**vars(full_args(out=str(tmp_path / "r")))))
    assert not (tmp_path / "r").exists()
