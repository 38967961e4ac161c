"""The seed cases the tests name without the harness (tests/conftest.py) are the harness's own."""

from edem_validation.catalog import seed_case_paths
from tests.conftest import CASES


def test_the_tests_seed_cases_are_the_catalogs():
    print("tests:", [p.stem for p in CASES])
    print("catalog:", [p.stem for p in seed_case_paths()])
    assert CASES == seed_case_paths()
