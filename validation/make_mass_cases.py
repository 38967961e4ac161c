"""Writes the bodies of the mass-model cases: ``python -m edem_validation.make_mass_cases`` (about two
minutes; ``--ensembles``: the ensembles' columns only, about 20 s).

Every body set is polydisperse: equivalent radius ``r = √(ab)`` uniform in [4, 6] mm (sand-to-gravel
grains, the size 2D DEM studies of piles and column collapses use), aspect ratio ``a/b`` uniform in
[1.2, 2.5] for ellipses, and the circles of a circle case have the same equivalent radii (equal areas), so
that a pair of cases differs by shape alone. Bodies start on a loose lattice of rows (:func:`rows`) with
gaps, at rest.

- ``pour_*.csv``: 600 bodies on a lattice above a 0.4 m wide box (ellipses at random angles); the case
  pours them in and lets the bed settle.
- ``collapse_*.csv``: a column 0.15 m wide against the left wall, made by pouring 460 bodies into a
  0.15 m wide box with the case's own contact law (run here with :func:`edem.run`), then
  shrinking each body by its deepest overlap (:func:`clear`; up to ≈ 0.1 mm at the base), so that the case
  loads (the loader allows overlaps of 0.1 % of a half-size only); the case removes the right-hand wall.
- ``gas_ellipses.csv``: 300 ellipses on a lattice with random velocities (±0.5 m/s) and spins, for the
  momentum check without walls and gravity.
- ``ensembles/collapse_*s_seed{s}.csv``: the settled columns of the ensembles' collapses (below), one per
  seed s in ENSEMBLE_SEEDS, ENSEMBLE_BODIES bodies in a box ENSEMBLE_COLUMN wide.

The ensembles (:func:`ensemble_case`): small copies of the pour and the collapse, one per seed of
the initial jitter (the bodies' sizes, aspect ratios and angles), run in the core and in a reference engine
with the same seeds (validation/checks/ensembles.py). A pour's bodies come from :func:`lattice` in memory; a
collapse's settled column is read from its CSV (settling one costs about 2 s in the core).
"""

from __future__ import annotations

import csv
import math
import sys
import tomllib
from pathlib import Path

import numpy as np

from edem import CSV_COLUMNS

CASES = Path(__file__).resolve().parent / "cases"
DENSITY = 2650.0
"""Quartz (kg/m³)."""
RADIUS = (0.004, 0.006)
"""Range of the equivalent radius √(ab) (m)."""
ASPECT = (1.2, 2.5)
"""Range of the ellipses' aspect ratio a/b."""
GAP = 2e-4
"""Gap between neighbours on the lattice (m)."""
ENSEMBLES = CASES / "ensembles"
ENSEMBLE_SEEDS = (1, 2, 3, 4, 5)
"""The seeds of every ensemble, the same in every engine."""
ENSEMBLE_BODIES = 100
"""Bodies in an ensemble's case (at least 100; the cost of yade-levelset decides, see
docs/engines/yade-levelset.md)."""
ENSEMBLE_BOX = 0.1
"""Width of an ensemble pour's box (m): about ten grains, the bed about 0.1 m deep."""
ENSEMBLE_COLUMN = 0.07
"""Width of an ensemble collapse's column (m): about seven grains, 0.15 m high (aspect ratio ≈ 2)."""
ENSEMBLE_DURATION = {"pour": 0.4, "collapse": 0.5}
"""Seconds simulated: the pour's top row lands after ≈ 0.2 s and the bed is nearly at rest by 0.4 s
(measured: at most 1.0e-4 of the energy lost is left as kinetic energy, circles' seed 4 in the core); the
collapse's front stops after ≈ 3√(H/g) ≈ 0.4 s."""


def sizes(rng, n: int, shape: str) -> tuple[np.ndarray, np.ndarray]:
    """Semi-axes (a, b) of ``n`` bodies: equivalent radius uniform in RADIUS, ellipses' a/b in ASPECT."""
    r = rng.uniform(*RADIUS, n)
    if shape == "circle":
        return r, r.copy()
    ratio = np.sqrt(rng.uniform(*ASPECT, n))
    return r * ratio, r / ratio


def rows(a, b, angle, x0: float, width: float, y0: float, gap: float = GAP) -> np.ndarray:
    """Centres (n, 2) on rows from ``(x0, y0)`` upwards: each body's axis-aligned extent (``angle`` in
    radians) plus ``gap`` along a row of the given width, each row as high as its tallest body."""
    hx = np.hypot(a * np.cos(angle), b * np.sin(angle))
    hy = np.hypot(a * np.sin(angle), b * np.cos(angle))
    centres = np.empty((len(a), 2))
    x, y, row_start, row_height = x0, y0, 0, 0.0
    for k in range(len(a)):
        if x + 2.0 * hx[k] + gap > x0 + width and k > row_start:
            centres[row_start:k, 1] = y + gap + row_height
            x, y, row_start, row_height = x0, y + 2.0 * row_height + gap, k, 0.0
        centres[k, 0] = x + gap + hx[k]
        x += 2.0 * hx[k] + gap
        row_height = max(row_height, hy[k])
    centres[row_start:, 1] = y + gap + row_height
    return centres


def body_table(shape: str, a, b, centres, angle, velocity=None, spin=None) -> list[dict]:
    """Rows of a bodies CSV (angle in degrees, as the case files take it)."""
    n = len(a)
    velocity = np.zeros((n, 2)) if velocity is None else velocity
    spin = np.zeros(n) if spin is None else spin
    return [{"shape": shape, "a": float(a[k]), "b": "" if shape == "circle" else float(b[k]),
             "density": DENSITY, "x": float(centres[k, 0]), "y": float(centres[k, 1]),
             "angle": math.degrees(float(angle[k])), "vx": float(velocity[k, 0]), "vy": float(velocity[k, 1]),
             "spin": float(spin[k])} for k in range(n)]


def body_dicts(table: list[dict]) -> list[dict]:
    """The CSV rows as ``[[bodies]]`` tables of a case dictionary."""
    out = []
    for row in table:
        body = {"shape": row["shape"], "a": row["a"], "density": row["density"],
                "position": [row["x"], row["y"]], "angle": row["angle"], "velocity": [row["vx"], row["vy"]],
                "spin": row["spin"]}
        if row["shape"] != "circle":
            body["b"] = row["b"]
        out.append(body)
    return out


def write_csv(path: Path, table: list[dict]) -> None:
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=CSV_COLUMNS)
        writer.writeheader()
        for row in table:
            writer.writerow({k: repr(float(v)) if isinstance(v, float) else v for k, v in row.items()})


def lattice(seed: int, n: int, shape: str, x0: float, width: float, y0: float) -> list[dict]:
    """``n`` bodies at rest on rows, ellipses at uniformly random angles."""
    rng = np.random.default_rng(seed)
    a, b = sizes(rng, n, shape)
    angle = rng.uniform(0.0, math.pi, n) if shape == "ellipse" else np.zeros(n)
    return body_table(shape, a, b, rows(a, b, angle, x0, width, y0), angle)


def settled_column(shape: str, width: float, n: int, seed: int) -> list[dict]:
    """A column of ``n`` bodies poured into a box ``width`` wide and settled with the contact law of
    ``collapse_{shape}s.toml``, each body then shrunk just enough to clear its overlaps (:func:`clear`)."""
    from edem import case_from_dict, run

    with open(CASES / f"collapse_{shape}s.toml", "rb") as fh:
        contact = tomllib.load(fh)["contact"]
    bodies = lattice(seed, n, shape, 0.0, width, 0.0)
    walls = [{"point": [0.0, 0.0], "normal": [0.0, 1.0]}, {"point": [0.0, 0.0], "normal": [1.0, 0.0]},
             {"point": [width, 0.0], "normal": [-1.0, 0.0]}]
    data = {"name": f"column_{shape}", "duration": 0.8, "contact": contact, "walls": walls,
            "output_interval": 0.8, "bodies": body_dicts(bodies)}
    result = run(case_from_dict(data))
    for row, final in zip(bodies, result.final, strict=True):
        row.update(x=final["x"], y=final["y"], angle=math.degrees(final["angle"]))
    return clear(bodies, walls)


def clear(table: list[dict], walls: list[dict], margin: float = 1e-6) -> list[dict]:
    """Shrink each body about its centre by its deepest overlap (with a body or a wall) plus ``margin``, as
    a fraction of its smaller half-size: a support function is at least that half-size, so every overlap
    becomes a gap. A settled bed's overlaps are a few per cent of a half-size at the bottom, nil on top."""
    from edem import Body, Shape, bounding_circle_pairs, pair_geometry, wall_geometry

    bodies = [Body(Shape(r["shape"], r["a"], r["a"] if r["b"] == "" else r["b"]), r["density"],
                   (r["x"], r["y"]), math.radians(r["angle"])) for r in table]
    deepest = np.zeros(len(bodies))
    for i, j in bounding_circle_pairs(bodies):
        bi, bj = bodies[i], bodies[j]
        geo = pair_geometry(bi.position, bi.angle, bi.shape.a, bi.shape.b, bj.position, bj.angle, bj.shape.a,
                            bj.shape.b)
        if geo is not None:
            deepest[[i, j]] = np.maximum(deepest[[i, j]], geo.depth)
    for k, body in enumerate(bodies):
        for wall in walls:
            for geo in wall_geometry(body.shape.code, body.shape.a, body.shape.b, body.position, body.angle,
                                     wall["point"], wall["normal"]):
                deepest[k] = max(deepest[k], geo.depth)
    for row, body, depth in zip(table, bodies, deepest, strict=True):
        factor = 1.0 - (depth + margin) / min(body.shape.a, body.shape.b)
        row["a"] *= factor
        if row["b"] != "":
            row["b"] *= factor
    return table


def ensemble_case(kind: str, shape: str, seed: int):
    """The ensemble case ``{kind}_{shape}s@seed{seed}`` (kind "pour" or "collapse"): the mass model's contact
    law and walls (``{kind}_{shape}s.toml``), ENSEMBLE_BODIES bodies of the seed, ENSEMBLE_DURATION."""
    from edem import case_from_dict

    path = CASES / f"{kind}_{shape}s.toml"
    with open(path, "rb") as fh:
        data = tomllib.load(fh)
    data.update(name=f"{kind}_{shape}s@seed{seed}", duration=ENSEMBLE_DURATION[kind])
    if kind == "pour":
        del data["bodies_csv"]
        data["bodies"] = body_dicts(lattice(seed, ENSEMBLE_BODIES, shape, 0.0, ENSEMBLE_BOX, 0.02))
        data["walls"][2]["point"] = [ENSEMBLE_BOX, 0.0]
    else:
        data["bodies_csv"] = str(column_path(shape, seed).relative_to(CASES))
    return case_from_dict(data, path)


def column_path(shape: str, seed: int) -> Path:
    return ENSEMBLES / f"collapse_{shape}s_seed{seed}.csv"


def write_columns() -> None:
    """The ensembles' settled columns, one CSV per shape and seed."""
    ENSEMBLES.mkdir(exist_ok=True)
    for shape in ("ellipse", "circle"):
        for seed in ENSEMBLE_SEEDS:
            write_csv(column_path(shape, seed), settled_column(shape, ENSEMBLE_COLUMN, ENSEMBLE_BODIES, seed))


def main(argv: list[str]) -> None:
    write_columns()
    if argv == ["--ensembles"]:
        return
    for shape in ("ellipse", "circle"):
        write_csv(CASES / f"pour_{shape}s.csv", lattice(11, 600, shape, 0.0, 0.4, 0.02))
        write_csv(CASES / f"collapse_{shape}s.csv", settled_column(shape, 0.15, 460, 12))
    rng = np.random.default_rng(13)
    a, b = sizes(rng, 300, "ellipse")
    angle = rng.uniform(0.0, math.pi, 300)
    velocity, spin = rng.uniform(-0.5, 0.5, (300, 2)), rng.uniform(-50.0, 50.0, 300)
    write_csv(CASES / "gas_ellipses.csv",
              body_table("ellipse", a, b, rows(a, b, angle, 0.0, 0.25, 0.0, gap=2e-3), angle, velocity, spin))


if __name__ == "__main__":
    main(sys.argv[1:])
