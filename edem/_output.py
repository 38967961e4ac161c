"""What every engine returns and writes: a trajectory, the impacts and a summary.

An *impact* is one contact of a body with another body or a wall, from its first touch to its separation
(summary.json's ``impacts``, :attr:`RunResult.impacts`; a resting contact is one impact that stays open).
The core and each reference adapter fill a :class:`RunResult` with the same two recorders, so that
``trajectory.csv`` and ``summary.json`` mean the same thing whatever engine produced them.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ._safety import staged

TRAJECTORY_COLUMNS = ("t", "body", "x", "y", "angle", "vx", "vy", "omega")
STATE_FIELDS = ("x", "y", "angle", "vx", "vy", "omega")


@dataclass
class RunResult:
    case: str
    engine: str
    engine_version: str
    dt: float
    steps: int
    wall_time_s: float
    trajectory: dict[str, np.ndarray]
    impacts: Sequence[dict]  # a list, or the core's compact Impacts
    final: list[dict]
    parameters: dict = field(default_factory=dict)
    energy: dict[str, np.ndarray] | None = None
    outflow: np.ndarray | None = None  # (m, 3): t, body, mass of each exit through a sink (edem._sinks)

    def summary(self) -> dict:
        return {
            "case": self.case,
            "engine": self.engine,
            "engine_version": self.engine_version,
            "dt": self.dt,
            "steps": self.steps,
            "wall_time_s": self.wall_time_s,
            "impacts": self.impacts,
            "final": self.final,
            "parameters": self.parameters,
        }

    def body_track(self, body: int) -> dict[str, np.ndarray]:
        """One body's samples, column by column."""
        mask = self.trajectory["body"] == body
        return {k: v[mask] for k, v in self.trajectory.items()}


class TrajectoryRecorder:
    """Samples every body's state at t = 0, every ``interval`` seconds, and at the end (an interval below
    the engine's dt samples every step)."""

    def __init__(self, n_bodies: int, interval: float):
        self.n, self.interval, self.next_t = n_bodies, interval, 0.0
        self.tol = 1e-12 * max(interval, 1.0)
        self.rows: list[np.ndarray] = []
        self.last_t = -np.inf

    def due(self, t: float) -> bool:
        return t >= self.next_t - self.tol

    def record(self, t: float, state: np.ndarray) -> None:
        """``state`` is (n, 6): x, y, angle, vx, vy, omega per body."""
        block = np.empty((self.n, 8))
        block[:, 0] = t
        block[:, 1] = np.arange(self.n)
        block[:, 2:] = state
        self.rows.append(block)
        self.last_t = t
        if self.next_t <= t + self.tol:  # the first multiple of the interval beyond t (+ tolerance)
            self.next_t = (math.floor((t + self.tol) / self.interval) + 1.0) * self.interval

    def maybe_record(self, t: float, state_fn) -> None:
        if self.due(t):
            self.record(t, state_fn())

    def finish(self, t: float, state: np.ndarray) -> dict[str, np.ndarray]:
        if t > self.last_t:
            self.record(t, state)
        data = np.concatenate(self.rows) if self.rows else np.empty((0, 8))
        out = {name: data[:, k].copy() for k, name in enumerate(TRAJECTORY_COLUMNS)}
        out["body"] = out["body"].astype(int)
        return out


def _velocity(row) -> dict:
    return {"vx": float(row[0]), "vy": float(row[1]), "omega": float(row[2])}


class ImpactRecorder:
    """The impacts per (body, other): ``pre`` is the body's state on the step before the contact
    starts, ``post`` on the first step after it ends. ``other`` is ``"wall:K"`` or ``"body:K"``; a
    two-body contact is listed once for each body. An impact still open at the end has ``post: null``."""

    def __init__(self, velocities: np.ndarray):
        self.prev = np.array(velocities, dtype=float)
        self.open: dict[tuple[int, str], dict] = {}
        self.done: list[dict] = []

    def step(self, t: float, velocities: np.ndarray, contacts) -> None:
        """``velocities`` (n, 3) after the step at time t; ``contacts`` the (body, other) pairs in contact."""
        now = set(contacts)
        for key in now - self.open.keys():
            self.open[key] = {
                "body": key[0],
                "other": key[1],
                "t_start": t,
                "t_end": None,
                "pre": _velocity(self.prev[key[0]]),
                "post": None,
            }
        for key in [k for k in self.open if k not in now]:
            impact = self.open.pop(key)
            impact["t_end"] = t
            impact["post"] = _velocity(velocities[key[0]])
            self.done.append(impact)
        self.prev = np.array(velocities, dtype=float)

    def finish(self) -> list[dict]:
        impacts = self.done + list(self.open.values())
        return sorted(impacts, key=lambda e: (e["t_start"], e["body"], e["other"]))


class Impacts(Sequence):
    """The impacts held as arrays (the core's compiled path: a packed bed of 64000 bodies has ~270k of
    them), each item the dict :class:`ImpactRecorder` makes: ``body``, ``other``, ``t_start``, ``t_end``,
    ``pre``, ``post`` (``t_end`` and ``post`` None while open). ``other`` holds codes into ``names`` (the
    "wall:K" / "body:K" strings), ``pre`` and ``post`` (n, 3) arrays of (vx, vy, ω) (``post`` NaN while
    open); sorted as ImpactRecorder sorts them, by (t_start, body, other's name)."""

    def __init__(self, body, other, names: list[str], t_start, t_end, pre, post):
        rank = np.empty(len(names), dtype=np.int64)
        rank[sorted(range(len(names)), key=names.__getitem__)] = np.arange(len(names))
        order = np.lexsort((rank[other], body, t_start))
        self.names = names
        self.body, self.other, self.pre, self.post = body[order], other[order], pre[order], post[order]
        self.t_start, self.t_end = t_start[order], t_end[order]

    def __len__(self) -> int:
        return len(self.body)

    def __getitem__(self, k):
        if isinstance(k, slice):
            return [self[m] for m in range(*k.indices(len(self)))]
        closed = not math.isnan(self.t_end[k])
        return {"body": int(self.body[k]), "other": self.names[self.other[k]],
                "t_start": float(self.t_start[k]), "t_end": float(self.t_end[k]) if closed else None,
                "pre": _velocity(self.pre[k]), "post": _velocity(self.post[k]) if closed else None}

    def __eq__(self, other) -> bool:
        return isinstance(other, Sequence) and list(self) == list(other)


def final_states(state: np.ndarray) -> list[dict]:
    return [
        {"body": k, **{name: float(v) for name, v in zip(STATE_FIELDS, row, strict=True)}}
        for k, row in enumerate(state)
    ]


def write_run(result: RunResult, out: Path, force: bool = False) -> Path:
    """Write ``trajectory.csv``, ``summary.json`` (and ``energy.csv``, and ``outflow.csv`` with sinks) into
    ``out`` atomically through :func:`edem._safety.staged`: a folder edem did not write is refused (or, with
    ``force``, moved aside)."""
    with staged(out, "run", force=force, case=result.case, engine=result.engine) as tmp:
        tr = result.trajectory
        table = np.column_stack([tr[c] for c in TRAJECTORY_COLUMNS]) if len(tr["t"]) else np.empty((0, 8))
        fmt = ["%.17g", "%d"] + ["%.17g"] * 6
        np.savetxt(
            tmp / "trajectory.csv",
            table,
            delimiter=",",
            header=",".join(TRAJECTORY_COLUMNS),
            comments="",
            fmt=fmt,
        )
        if result.energy is not None:
            cols = list(result.energy)
            np.savetxt(
                tmp / "energy.csv",
                np.column_stack([result.energy[c] for c in cols]),
                delimiter=",",
                header=",".join(cols),
                comments="",
                fmt="%.17g",
            )
        if result.outflow is not None:
            np.savetxt(tmp / "outflow.csv", result.outflow, delimiter=",", header="t,body,mass", comments="",
                       fmt=["%.17g", "%d", "%.17g"])
        _write_summary(result.summary(), tmp / "summary.json")
    return Path(out)


def _write_summary(summary: dict, path: Path) -> None:
    """``summary`` as JSON, its impacts written one per line as they come (no list of them all)."""
    impacts = summary.pop("impacts")
    head = json.dumps(summary, indent=1)
    with open(path, "w") as out:
        out.write(head[:-2] + ',\n "impacts": [')
        for k, impact in enumerate(impacts):
            out.write(("\n  " if k == 0 else ",\n  ") + json.dumps(impact))
        out.write("\n ]\n}\n")


def read_summary(out: Path) -> dict:
    return json.loads((Path(out) / "summary.json").read_text())
