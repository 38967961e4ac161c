"""The reference engines, registered in the group ``edem.engines`` (this project's pyproject) as pymunk,
yade-circle, yade-clump, yade-levelset and analytic."""

from edem.engines import Engine
from edem.errors import EngineRefusal

PYMUNK = Engine("edem_reference.pymunk_engine:run", default_resolution=64, min_resolution=3,
                min_reason="an ellipse as a polygon needs 3 or more vertices",
                max_resolution=1024, max_reason="its solver sweeps grow as N²/4", ellipse_elements=True)
YADE_CIRCLE = Engine("edem_reference.yade_engine:run_circle")
YADE_CLUMP = Engine(
    "edem_reference.yade_engine:run_clump", default_resolution=9, min_resolution=3, ellipse_elements=True,
    min_reason="fewer than 3 spheres do not span an ellipse's length and width (1 sphere is a circle, 2 a "
               "dumbbell without its middle)")
YADE_LEVELSET = Engine(
    "edem_reference.yade_levelset:run", default_resolution=40, min_resolution=4,
    min_reason="below 4 grid steps per semi-minor axis the grid, 2 steps past the body, no longer resolves "
               "an ellipse (n = 5 is already 0.12 v0 off n = 80 on a first impact)")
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
