"""Loading at scale: the cell-grid pair search equals brute force, and the vectorised start checks
flag exactly what the per-body geometry flags. Speed itself is measured outside the suite
(docs/measurements.md, "Loading a case")."""

import itertools
import math
import time
import tracemalloc

import numpy as np
import pytest

from edem._case import OVERLAP_TOLERANCE, case_from_dict
from edem._errors import CaseError
from edem._geometry import pair_geometry, wall_geometry
from edem._neighbors import circle_pairs


def _brute(pos, radius):
    return [(i, j) for i, j in itertools.combinations(range(len(radius)), 2)
            if math.dist(pos[i], pos[j]) <= radius[i] + radius[j]]


@pytest.mark.slow
def test_grid_pairs_equal_brute_force():
    """150 random sets: sizes from 0 to 300 bodies, spreads over six decades, radii over three, bodies on a
    line and at coincident centres."""
    rng = np.random.default_rng(9)
    total = 0
    for trial in range(150):
        n = int(rng.integers(0, 300))
        spread = 10 ** rng.uniform(-3, 3)
        pos = rng.uniform(-spread, spread, (n, 2))
        if trial % 5 == 0:
            pos[:, 1] = 0.0
        if trial % 7 == 0 and n > 3:
            pos[1] = pos[2] = pos[0]
        radius = rng.uniform(0.01, 1.0, n) * 10 ** rng.uniform(-2, 1)
        got = [tuple(p) for p in circle_pairs(pos, radius).tolist()]
        expected = _brute(pos, radius)
        total += len(expected)
        assert got == expected, trial
    print(f"150 sets, {total} pairs, all equal to brute force")


def test_grid_pairs_touching_exactly():
    pos = np.array([[0.0, 0.0], [2.0, 0.0], [4.0 + 1e-9, 0.0]])
    assert circle_pairs(pos, np.ones(3)).tolist() == [[0, 1]]


def test_mixed_sizes_cost_what_the_small_ones_cost():
    """10,000 circles of r = 1 mm and one of 1 m 4 m below them: the grid's cell followed the largest body,
    all 10,000 in one cell, 5e7 candidate pairs and 3.2 GB (40,000: a MemoryError). Time and peak traced
    memory of the pair search, with and without the large circle."""
    side = 100
    k = np.arange(side * side)
    small = np.column_stack([0.0025 * (k % side), 0.0025 * (k // side)])
    figures = {}
    for label, pos, radius in (("small only", small, np.full(len(small), 0.001)),
                               ("with the large", np.vstack([small, [[0.0, -5.0]]]),
                                np.append(np.full(len(small), 0.001), 1.0))):
        tracemalloc.start()
        start = time.perf_counter()
        pairs = circle_pairs(pos, radius)
        figures[label] = (time.perf_counter() - start, tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
        seconds, peak = figures[label]
        print(f"{label}: {len(pairs)} pairs in {seconds:.3f} s, peak {peak / 1e6:.1f} MB")
        assert len(pairs) == 0
    assert figures["with the large"][1] < 4 * figures["small only"][1] + 10e6


def test_mixed_sizes_over_decades_equal_brute_force():
    """Radii over up to nine decades and a few very large circles among many small ones (the groups of the
    grid and the pairs between them), with zero radii, coincident centres and exact touching: the pairs equal
    brute force."""
    rng = np.random.default_rng(19)
    total = 0
    for trial in range(120):
        n = int(rng.integers(2, 250))
        radius = 10 ** rng.uniform(-4, 0, n) * 10 ** rng.uniform(-3, 2)
        if trial % 3 == 0:
            radius[rng.integers(0, n, 1 + n // 50)] *= 10 ** rng.uniform(2, 5)
        if trial % 11 == 0:
            radius[: n // 4] = 0.0
        pos = rng.uniform(-1, 1, (n, 2)) * radius.max() * rng.uniform(0.5, 20)
        if trial % 7 == 0 and n > 3:
            pos[1] = pos[2] = pos[0]
        if trial % 5 == 0 and n > 2:  # touching exactly (in floats)
            pos[0], pos[1] = [0.0, 0.0], [radius[0] + radius[1], 0.0]
        got = [tuple(p) for p in circle_pairs(pos, radius).tolist()]
        expected = _brute(pos, radius)
        total += len(expected)
        assert got == expected, trial
    print(f"120 mixed sets, {total} pairs, all equal to brute force")


def _bodies(rng, n, width):
    out = []
    for _ in range(n):
        kind = rng.choice(["circle", "ellipse"])
        a = float(rng.uniform(0.005, 0.02))
        body = {"shape": str(kind), "a": a, "density": 2650.0, "angle": float(rng.uniform(0, 360)),
                "position": [float(rng.uniform(0, width)), float(rng.uniform(-0.01, width))]}
        if kind == "ellipse":
            body["b"] = a * float(rng.uniform(0.3, 1.0))
        out.append(body)
    return out


def _case(bodies, walls=()):
    return {"duration": 0.01, "contact": {"stiffness": 1e6, "restitution": 0.5},
            "walls": list(walls), "bodies": bodies}


def _first_problem(bodies, walls):
    """The per-body, per-pair check the loader did before the grid (walls first, then pairs in order)."""
    shapes = [(b["a"], b.get("b", b["a"]), b["position"], math.radians(b["angle"]), b["shape"])
              for b in bodies]
    for k, (a, b, p, th, kind) in enumerate(shapes):
        for w in walls:
            code = 0 if kind == "circle" else 1
            depth = max((g.depth for g in wall_geometry(code, a, b, p, th, w["point"], w["normal"])),
                        default=0.0)
            if depth > OVERLAP_TOLERANCE * min(a, b):
                return f"bodies[{k}].position"
    for i, j in itertools.combinations(range(len(shapes)), 2):
        ai, bi, pi, ti, _ = shapes[i]
        aj, bj, pj, tj, _ = shapes[j]
        geo = pair_geometry(pi, ti, ai, bi, pj, tj, aj, bj)
        if geo is not None and geo.depth > OVERLAP_TOLERANCE * min(ai, bi, aj, bj):
            return f"bodies[{i}] and bodies[{j}]"
    return None


@pytest.mark.parametrize("seed", range(12))
def test_start_checks_equal_the_per_pair_check(seed):
    """Random sets of 30 circles and ellipses, sparse to crowded, with a floor and a tilted wall: the
    loader flags the same first body (or pair) as a check of every body and every pair."""
    rng = np.random.default_rng(seed)
    bodies = _bodies(rng, 30, width=[0.2, 0.5, 1.0, 3.0][seed % 4])
    walls = [{"point": [0.0, 0.0], "normal": [0.0, 1.0]}, {"point": [-0.05, 0.0], "normal": [1.0, 0.3]}]
    expected = _first_problem(bodies, walls)
    try:
        case_from_dict(_case(bodies, walls))
        got = None
    except CaseError as exc:
        got = exc.field
    print(f"seed {seed}: expected {expected}, loader {got}")
    assert got == expected


def test_overlap_found_among_many():
    """One overlapping pair planted among 20 000 spaced bodies is the one named."""
    side = 141
    bodies = [{"shape": "ellipse", "a": 0.015, "b": 0.0075, "density": 2650.0, "angle": 30.0 * (k % 7),
               "position": [0.04 * (k % side), 0.04 * (k // side)]} for k in range(side * side)]
    case_from_dict(_case(bodies))
    bodies[9000]["position"] = [bodies[9001]["position"][0] - 0.02, bodies[9001]["position"][1]]
    bodies[9000]["angle"] = bodies[9001]["angle"] = 0.0
    with pytest.raises(CaseError, match="overlap") as exc:
        case_from_dict(_case(bodies))
    print(exc.value)
    assert exc.value.field == "bodies[9000] and bodies[9001]"
