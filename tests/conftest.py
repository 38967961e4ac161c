"""What the three layers of tests share (tests/core/, tests/engines/, tests/harness/): the layer's marker on
each test, the seed cases' paths and a one-body case builder. It imports the core only: tests/core/ runs
without the adapters and the harness installed."""

import math
from pathlib import Path

import pytest

from edem._case import case_from_dict

ROOT = Path(__file__).resolve().parents[1]
SEED_CASES = (
    "drop_ar15_mu00", "drop_ar15_mu05", "drop_ar20_mu00", "drop_ar20_mu05",
    "launch_circle", "launch_ellipse", "launch_rectangle",
    "collide_headon", "collide_oblique",
)  # fmt: skip
"""The seed paper's cases (Figs. 2-5), named here so that the core layer finds them without importing the
harness; ``tests/harness/test_catalog.py`` checks that the list is the harness's own."""
CASES = [ROOT / "validation" / "cases" / f"{name}.toml" for name in SEED_CASES]
LAYERS = ("core", "engines", "harness")


def pytest_collection_modifyitems(items):
    """Mark each test with its layer, the folder it lives in (``pytest -m core`` runs the core layer)."""
    for item in items:
        path = item.path.resolve()
        layer = path.relative_to(ROOT / "tests").parts[0] if path.is_relative_to(ROOT / "tests") else None
        if layer in LAYERS:
            item.add_marker(getattr(pytest.mark, layer))


def one_body_case(
    shape="ellipse",
    a=0.014142135623730952,
    b=0.0070710678118654745,
    angle=0.0,
    height=0.05,
    restitution=0.8,
    friction=0.0,
    stiffness=1e7,
    kt_ratio=1.0,
    damping_mass="contact",
    duration=0.12,
    velocity=(0.0, 0.0),
    dt=None,
    gravity=(0.0, -9.81),
    spin=0.0,
):
    """A single body whose lowest point starts ``height`` above a floor at y = 0 (angle in degrees)."""
    th = math.radians(angle)
    low = {
        "circle": a,
        "ellipse": math.sqrt(a * a * math.sin(th) ** 2 + b * b * math.cos(th) ** 2),
        "rectangle": a * abs(math.sin(th)) + b * abs(math.cos(th)),
    }[shape]
    body = {
        "shape": shape,
        "a": a,
        "density": 2650.0,
        "position": [0.0, height + low],
        "angle": angle,
        "velocity": list(velocity),
        "spin": spin,
    }
    if shape != "circle":
        body["b"] = b
    data = {
        "name": f"{shape}_{angle}",
        "duration": duration,
        "gravity": list(gravity),
        "contact": {
            "stiffness": stiffness,
            "restitution": restitution,
            "friction": friction,
            "tangential_stiffness_ratio": kt_ratio,
            "damping_mass": damping_mass,
        },
        "walls": [{"point": [0.0, 0.0], "normal": [0.0, 1.0]}],
        "bodies": [body],
    }
    if dt is not None:
        data["dt"] = dt
    return case_from_dict(data)


@pytest.fixture
def make_case():
    return one_body_case
