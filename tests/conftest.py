import math
from pathlib import Path

import pytest

from edem.case import case_from_dict
from edem_validation.catalog import seed_case_paths

ROOT = Path(__file__).resolve().parents[1]
CASES = seed_case_paths()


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
