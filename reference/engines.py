"""The reference engines, registered in the group ``edem.engines`` (this project's pyproject) as pymunk,
yade-circle, yade-clump, yade-levelset and analytic."""

from edem import Engine, EngineRefusal

YADE_STEP = 280.0
"""YADE's fixed cost of a step in body-steps (0.18 µs each): measured 47–64 µs per step of one body (a drop at
rest on its floor, yade-circle, yade-clump:9, yade-levelset:10): its engine loop and, up to 16 bodies, the
adapters' per-step Python hook."""
PYMUNK = Engine("edem_reference.pymunk_engine:run", default_resolution=64, min_resolution=3,
                min_reason="an ellipse as a polygon needs 3 or more vertices",
                max_resolution=1024, max_reason="its solver sweeps grow as N²/4", ellipse_elements=True,
                step_overhead=60.0)  # measured: 11.2 µs per step of one free 64-gon
YADE_CIRCLE = Engine("edem_reference.yade_engine:run_circle", step_overhead=YADE_STEP)
YADE_CLUMP = Engine(
    "edem_reference.yade_engine:run_clump", default_resolution=9, min_resolution=3,
    min_reason="fewer than 3 spheres do not span an ellipse's length and width (1 sphere is a circle, 2 a "
               "dumbbell without its middle)",
    max_resolution=1024,
    max_reason="a clump's member spheres overlap each other, and YADE's collider meets every overlapping "
               "pair at the start, about n²/3 of them (the seed drop's first 20 steps: 0.64 s at n = 10000, "
               "5.5 s at 30000, 22.6 s at 60000), while the bumps between members, about 1.1 b/n² at a/b = 2 "
               "(11 nm for b = 1 cm at n = 1000), are already far below a contact's overlap",
    elements="edem_reference.yade_engine:sphere_count", step_overhead=YADE_STEP)
YADE_LEVELSET = Engine(
    "edem_reference.yade_levelset:run", default_resolution=40, min_resolution=4,
    min_reason="below 4 grid steps per semi-minor axis the grid, 2 steps past the body, no longer resolves "
               "an ellipse (n = 5 is already 0.12 v0 off n = 80 on a first impact)",
    max_resolution=640,
    max_reason="a body's grid holds about 8n²·a/b points, computed in Python and passed to YADE as JSON "
               "(n = 640: 6.6 million for the seed's a/b = 2 ellipse, 0.93 GB and 10.5 s to build; n = 1280: "
               "26 million, 3.3 GB, 48 s)",
    elements="edem_reference.yade_levelset:surface_nodes",
    grid_points="edem_reference.yade_levelset:grid_points", step_overhead=YADE_STEP)
ANALYTIC = Engine("edem_reference.analytic:run", steps=False)


def refuse_segments_and_sinks(engine: str, case, why: str) -> None:
    """EngineRefusal naming the first segment wall or sink of ``case``: ``engine`` does not model them."""
    segments = [k for k, w in enumerate(case.walls) if w.is_segment]
    if segments:
        wall = case.walls[segments[0]]
        raise EngineRefusal(f"{engine}: wall {segments[0]} is a segment (start {list(wall.point)}, end "
                            f"{list(wall.end)}); {engine} has infinite walls only: {why}")
    if case.sinks:
        raise EngineRefusal(f"{engine}: the case has {len(case.sinks)} sink(s); {engine} does not take "
                            "bodies out or reinsert them (run it in edem, pymunk, yade-circle or yade-clump)")
