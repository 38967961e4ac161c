"""The seed's contact test (faithful path) against the independent oracle of ``tests/core/oracle.py``.

100,000 seeded random pairs in five categories. The verdicts must agree everywhere outside a tangency band:
a pair is in the band when moving ellipse j by ±EPS·L along the centre line (L the pair's largest
semi-axis; the global x axis if the centres coincide) changes the oracle's verdict, or the oracle calls
either position, or the pair itself, touching. Outside the band the seed's "touching" counts as a
disagreement. Since the common normal n of two touching convex bodies satisfies
``n·(c_j − c_i) >= b_i + b_j``, a shift along the centre line changes the gap by at least 1/10 of the
shift here (aspect ratio <= 10), so outside the band the gap exceeds 1e-10 L.
"""

import math
import time

import numpy as np
import pytest

from edem._pencil import seed_contact

from .oracle import NAMES, OVERLAPPING, SEPARATED, TOUCHING, pair_status, tangent_distance

EPS = 1e-9
SEED = 20240611
CODES = {"separated": SEPARATED, "touching": TOUCHING, "overlapping": OVERLAPPING}


def test_oracle_hand_cases():
    zero = np.zeros((1, 2))

    def status(ci, ti, ai, bi, cj, tj, aj, bj):
        return NAMES[int(pair_status(np.array([ci]), [ti], [ai], [bi], np.array([cj]), [tj], [aj], [bj])[0])]

    assert status((0, 0), 0, 1, 1, (1, 0), 0, 1, 1) == "overlapping"
    assert status((0, 0), 0, 1, 1, (2, 0), 0, 1, 1) == "touching"
    assert status((0, 0), 0, 1, 1, (3, 0), 0, 1, 1) == "separated"
    assert status((0, 0), 0, 2, 2, (1, 0), 0, 1, 1) == "overlapping"  # internal tangency
    assert status((0, 0), 0, 2, 2, (0.3, 0), 0, 1, 1) == "overlapping"  # containment
    assert status((0, 0), 0.0, 2, 1, (2.5, 0), 0, 0.5, 0.2) == "touching"
    assert status((0, 0), 0.0, 2, 1, (2.5 + 1e-6, 0), 0, 0.5, 0.2) == "separated"
    assert status((0, 0), 0.0, 2, 1, (2.5 - 1e-6, 0), 0, 0.5, 0.2) == "overlapping"
    assert status((0, 0), 0.0, 2, 1, (0, 0), math.pi / 2, 2, 1) == "overlapping"
    t = tangent_distance(zero, np.zeros(1), np.array([2.0]), np.array([1.0]), np.array([[0.0, 1.0]]),
                         np.array([math.pi / 2]), np.array([0.7]), np.array([0.3]))
    assert abs(t[0] - 1.7) < 1e-12


def sample(rng, n, near=False, round_=False, inner=False):
    size_i = rng.uniform(0.1, 1.0, n)
    size_j = size_i * np.exp(rng.uniform(-math.log(10), math.log(10), n))
    if round_:
        asp_i, asp_j = rng.uniform(1.0, 1.001, n), rng.uniform(1.0, 1.001, n)
    else:
        asp_i, asp_j = np.exp(rng.uniform(0.0, math.log(10), (2, n)))
    ai, bi, aj, bj = size_i, size_i / asp_i, size_j, size_j / asp_j
    swap = rng.random(n) < 0.5  # the long axis is along the body x or y axis
    ai[swap], bi[swap] = bi[swap].copy(), ai[swap].copy()
    if inner:  # j smaller than i's small axis, anywhere from concentric to straddling i's boundary
        aj = np.minimum(ai, bi) * rng.uniform(0.05, 0.5, n) * rng.uniform(1.0, 3.0, n)
        bj = aj / rng.uniform(1.0, 5.0, n)
    ti, tj = rng.uniform(-math.pi, math.pi, (2, n))
    ci = rng.uniform(-1.0, 1.0, (n, 2))
    phi = rng.uniform(-math.pi, math.pi, n)
    u = np.stack([np.cos(phi), np.sin(phi)], axis=1)
    reach = np.maximum(ai, bi) + np.maximum(aj, bj)
    if near:
        t = tangent_distance(ci, ti, ai, bi, u, tj, aj, bj)
        offset = np.exp(rng.uniform(math.log(1e-13), math.log(1e-3), n)) * rng.choice([-1.0, 1.0], n)
        t = t + offset * np.maximum(np.maximum(ai, bi), np.maximum(aj, bj))
    elif inner:
        t = rng.uniform(0.0, 1.0, n) * np.maximum(ai, bi)
        t[: n // 10] = 0.0
    else:
        t = rng.uniform(0.0, 1.1, n) * reach
    return ci, ti, ai, bi, ci + t[:, None] * u, tj, aj, bj


def in_band(ci, ti, ai, bi, cj, tj, aj, bj, centre_status):
    size = np.maximum(np.maximum(ai, bi), np.maximum(aj, bj))
    e = cj - ci
    dist = np.linalg.norm(e, axis=1)
    e = np.where(dist[:, None] > 0.0, e / np.where(dist > 0.0, dist, 1.0)[:, None], [1.0, 0.0])
    step = EPS * size[:, None] * e
    minus = pair_status(ci, ti, ai, bi, cj - step, tj, aj, bj)
    plus = pair_status(ci, ti, ai, bi, cj + step, tj, aj, bj)
    return (minus != plus) | (minus == TOUCHING) | (plus == TOUCHING) | (centre_status == TOUCHING)


@pytest.mark.slow
def test_seed_agrees_with_oracle_outside_tangency_band():
    rng = np.random.default_rng(SEED)
    categories = {
        "general": {"n": 30_000},
        "near-tangent": {"n": 30_000, "near": True},
        "nearly circular": {"n": 10_000, "round_": True},
        "nearly circular near-tangent": {"n": 15_000, "near": True, "round_": True},
        "small inside / straddling": {"n": 15_000, "inner": True},
    }
    total, total_outside, seed_time = 0, 0, 0.0
    failures = []
    print(f"\n{'category':30s} {'pairs':>6s} {'band':>6s} {'oracle sep/touch/over':>22s} "
          f"{'seed sep/touch/over':>22s} {'disagree':>8s}")
    for name, kw in categories.items():
        n = kw.pop("n")
        pairs = sample(rng, n, **kw)
        oracle = pair_status(*pairs)
        band = in_band(*pairs, oracle)
        start = time.perf_counter()
        seed = np.array([CODES[seed_contact(*(v[k] for v in pairs), faithful=True).status]
                         for k in range(n)])
        seed_time += time.perf_counter() - start
        bad = (seed != oracle) & ~band
        total += n
        total_outside += int(np.count_nonzero(~band))
        failures += [(name, k, NAMES[int(oracle[k])], NAMES[int(seed[k])], [v[k] for v in pairs])
                     for k in np.flatnonzero(bad)[:5]]
        print(f"{name:30s} {n:6d} {int(band.sum()):6d} {np.bincount(oracle, minlength=3)!s:>22s} "
              f"{np.bincount(seed, minlength=3)!s:>22s} {int(bad.sum()):8d}")
    print(f"total {total} pairs, {total_outside} outside the band (EPS = {EPS:g}); "
          f"seed test {seed_time:.1f} s = {1e6 * seed_time / total:.1f} µs per pair")
    for f in failures:
        print("disagreement:", f)
    assert total == 100_000
    assert total_outside > 75_000
    assert not failures
