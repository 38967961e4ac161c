"""Animations of the seed cases: the engines side by side, each body drawn as that engine models it (read
from its run's parameters): the core's and yade-levelset's true ellipse (or rectangle, circle), YADE's
spheres (the clump's, or yade-circle's one equal-area sphere: ``parameters["bodies"][k]["spheres"]``),
pymunk's polygon (its ``parameters["resolution"]``-gon, :func:`ellipse_vertices`). The analytic engine has no
body model (a closed-form impact) and is left out.

Each animation is a small GIF (:data:`FRAMES` frames, outlines only, 16 colours), drawn with Agg and written
with Pillow; the cases are drawn in a process pool of the run's workers; ``--quick`` draws none.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from PIL import Image

from edem import CIRCLE, ELLIPSE, parse_engine
from edem_reference.pymunk_engine import ellipse_vertices

from .runner import worker_pool

FRAMES = 30
FRAME_MS = 120
PANEL_PX = 190
DPI = 60
OUTLINE_POINTS = 48


def _circle(u: float, v: float, r: float) -> np.ndarray:
    t = np.linspace(0.0, 2.0 * np.pi, OUTLINE_POINTS // 2 + 1)
    return np.column_stack([u + r * np.cos(t), v + r * np.sin(t)])


def _true_shape(shape) -> np.ndarray:
    if shape.code == CIRCLE:
        return _circle(0.0, 0.0, shape.a)
    if shape.code == ELLIPSE:
        t = np.linspace(0.0, 2.0 * np.pi, OUTLINE_POINTS + 1)
        return np.column_stack([shape.a * np.cos(t), shape.b * np.sin(t)])
    a, b = shape.a, shape.b
    return np.array([[a, b], [-a, b], [-a, -b], [a, -b], [a, b]])


def outlines(case, result) -> list[list[np.ndarray]]:
    """Per body, the closed outlines (in the body frame) of the body as ``result``'s engine models it."""
    name, _ = parse_engine(result.engine)
    bodies = result.parameters.get("bodies", [])
    out = []
    for k, body in enumerate(case.bodies):
        spheres = bodies[k].get("spheres") if k < len(bodies) else None
        if spheres:
            out.append([_circle(u, v, r) for u, v, r in spheres])
        elif name == "pymunk" and body.shape.code == ELLIPSE:
            points = np.array(ellipse_vertices(body.shape.a, body.shape.b, result.parameters["resolution"]))
            out.append([np.vstack([points, points[:1]])])
        else:
            out.append([_true_shape(body.shape)])
    return out


def _frames(result, n_bodies: int, times: np.ndarray) -> np.ndarray:
    """(frame, body, x/y/angle) at ``times``, interpolated in the trajectory."""
    out = np.empty((len(times), n_bodies, 3))
    for k in range(n_bodies):
        track = result.body_track(k)
        for j, key in enumerate(("x", "y", "angle")):
            out[:, k, j] = np.interp(times, track["t"], track[key])
    return out


def scene(case, results: dict, frames: int) -> dict:
    """What one animation needs, small enough to send to a pool worker: per engine its outlines and poses."""
    times = np.linspace(0.0, case.duration, frames)
    panels = [(label, outlines(case, r), _frames(r, len(case.bodies), times)) for label, r in results.items()]
    walls = [(w.point, w.normal) for w in case.walls]
    reach = max(b.shape.bounding_radius for b in case.bodies)
    return {"name": case.name, "times": times, "panels": panels, "walls": walls, "reach": reach}


def _limits(sc: dict) -> tuple[float, float, float, float]:
    poses = np.concatenate([p[2].reshape(-1, 3) for p in sc["panels"]])
    r = sc["reach"]
    x0, x1 = poses[:, 0].min() - r, poses[:, 0].max() + r
    y0, y1 = poses[:, 1].min() - r, poses[:, 1].max() + r
    for (px, py), _ in sc["walls"]:
        x0, x1, y0, y1 = min(x0, px), max(x1, px), min(y0, py - 0.5 * r), max(y1, py)
    pad = 0.08 * max(x1 - x0, y1 - y0)
    return x0 - pad, x1 + pad, y0 - pad, y1 + pad


def render(sc: dict, path: Path) -> Path:
    """Draw the scene's frames and write them as a looping GIF at ``path``."""
    x0, x1, y0, y1 = _limits(sc)
    aspect = min(2.5, max(0.6, (y1 - y0) / (x1 - x0)))
    count = len(sc["panels"])
    width = PANEL_PX * count / DPI
    fig = Figure(figsize=(width, PANEL_PX * aspect / DPI + 0.35), dpi=DPI)
    canvas = FigureCanvasAgg(fig)
    axes = fig.subplots(1, count, squeeze=False)[0]
    fig.subplots_adjust(left=0.01, right=0.99, bottom=0.01, top=0.86, wspace=0.05)
    lines, clock = [], fig.text(0.5, 0.955, "", ha="center", va="center", fontsize=9)
    for ax, (label, _, _) in zip(axes, sc["panels"], strict=True):
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(label, fontsize=8)
        for (px, py), (nx, ny) in sc["walls"]:
            ax.axline((px, py), (px - ny, py + nx), color="k", lw=1.5)
        lines.append(ax.add_collection(LineCollection([], colors="C0", linewidths=1.0)))
    images = []
    for f, t in enumerate(sc["times"]):
        for collection, (_, shapes, poses) in zip(lines, sc["panels"], strict=True):
            segments = []
            for k, body in enumerate(shapes):
                x, y, angle = poses[f, k]
                c, s = np.cos(angle), np.sin(angle)
                segments += [np.column_stack([x + c * o[:, 0] - s * o[:, 1], y + s * o[:, 0] + c * o[:, 1]])
                             for o in body]
            collection.set_segments(segments)
        clock.set_text(f"{sc['name']}   t = {t:.3f} s")
        canvas.draw()
        frame = Image.fromarray(np.asarray(canvas.buffer_rgba())[:, :, :3])
        images.append(frame.quantize(colors=16, method=Image.Quantize.MEDIANCUT))
    images[0].save(path, save_all=True, append_images=images[1:], duration=FRAME_MS, loop=0, optimize=True)
    return path


def _render(args) -> Path:
    return render(*args)


def seed_animations(context, results, workers: int, plot_dir: Path) -> dict[str, Path]:
    """An animation per seed case with at least one engine's run (``results``: the run's
    :class:`edem_validation.check.Results`): case name -> its GIF in ``plot_dir``, drawn in a pool of up to
    ``workers``; none in ``--quick`` (its budget is the test suite's: the pool and the frames cost a few
    seconds)."""
    if context.quick:
        return {}
    tasks = []
    for case in context.seed.values():
        got = {e: r for e, r in results.case_results(case.name).items() if parse_engine(e)[0] != "analytic"}
        if got:
            tasks.append((scene(case, got, FRAMES), plot_dir / f"{case.name}_animation.gif"))
    workers = min(workers, len(tasks))
    if workers <= 1:
        paths = [render(*task) for task in tasks]
    else:
        with worker_pool(workers) as pool:
            paths = list(pool.map(_render, tasks))
    return {sc["name"]: path for (sc, _), path in zip(tasks, paths, strict=True)}
