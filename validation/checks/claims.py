"""The seed paper's findings as measured claims: each claim compares a few seed cases' metrics, in every
engine; the core's and yade-levelset's verdicts are checked, the other engines' reported. It runs nothing of
its own (the case tables run the seed cases). Written to the report's "Claims" section and ``claims.csv``.
"""

from __future__ import annotations

from dataclasses import dataclass

from edem import parse_engine

from ..check import Check, Failure, Found, Planned
from ..document import Cell, Doc

CHECKED_CLAIM_ENGINES = ("edem", "yade-levelset")
"""Engines whose verdict on a claim is checked: the core, and the true-shape level-set engine that runs the
core's contact law (the others differ in law or shape, so their verdicts are reported)."""
NOISE = 0.05
"""A claimed difference must exceed 5% (relative to the larger value): the core's frictionless first-impact
spin is within 0.5% of theory and its dt error at T_c/50 is ~1e-3, so 5% is ten times the numerical error."""
HEADING = "Claims"
HEAD = ["claim", "engine", "verdict", "status", "measured"]
"""The columns of claims.csv, and of the report's table of the measured values."""


@dataclass(frozen=True)
class Claim:
    """``kind``: "differ" (the two cases' values differ by more than NOISE, every metric), "between" (the
    middle case's value lies strictly between the other two's) or "outside" (it does not)."""

    text: str
    kind: str
    cases: tuple[str, ...]
    metrics: tuple[str, ...]


CLAIMS = (
    Claim("The first impact depends on the aspect ratio (μ = 0): a/b = 1.5 and 2.0 differ by more than 5% "
          "in post-impact spin, apparent restitution and first rebound height", "differ",
          ("drop_ar15_mu00", "drop_ar20_mu00"), ("impact1_omega", "impact1_restitution", "bounce1_height")),
    Claim("The first impact depends on the aspect ratio (μ = 0.5): the same three quantities differ by more "
          "than 5%", "differ", ("drop_ar15_mu05", "drop_ar20_mu05"),
          ("impact1_omega", "impact1_restitution", "bounce1_height")),
    Claim("The first impact depends on friction (a/b = 2.0): μ = 0 and 0.5 differ by more than 5% in "
          "post-impact vx, spin, apparent restitution and first rebound height", "differ",
          ("drop_ar20_mu00", "drop_ar20_mu05"),
          ("impact1_vx", "impact1_omega", "impact1_restitution", "bounce1_height")),
    Claim("The first impact depends on friction (a/b = 1.5): the same four quantities differ by more than 5%",
          "differ", ("drop_ar15_mu00", "drop_ar15_mu05"),
          ("impact1_vx", "impact1_omega", "impact1_restitution", "bounce1_height")),
    Claim("The ellipse behaves between the circle and the rectangle: its horizontal travel and total "
          "rotation lie between theirs", "between", ("launch_circle", "launch_ellipse", "launch_rectangle"),
          ("travel_x", "rotation")),
    Claim("So do its first-impact vx and apparent restitution", "between",
          ("launch_circle", "launch_ellipse", "launch_rectangle"), ("impact1_vx", "impact1_restitution")),
    Claim("But not its first-impact spin and first rebound height: the ellipse's lie outside the range of "
          "the circle's and the rectangle's", "outside",
          ("launch_circle", "launch_ellipse", "launch_rectangle"), ("impact1_omega", "bounce1_height")),
)


def relative_difference(x: float, y: float) -> float:
    return abs(x - y) / max(abs(x), abs(y)) if max(abs(x), abs(y)) > 0.0 else 0.0


def evaluate_claim(claim: Claim, values: dict) -> tuple[bool | None, str]:
    """Whether the claim holds for one engine's ``values`` (case -> metric -> value), and the measurements;
    None when a value is missing."""
    try:
        got = [[values[c][m] for c in claim.cases] for m in claim.metrics]
    except KeyError as exc:
        return None, f"not measured: {exc.args[0]}"
    parts, holds = [], True
    for m, vals in zip(claim.metrics, got, strict=True):
        shown = " / ".join(f"{v:.4g}" for v in vals)
        if claim.kind == "differ":
            rel = relative_difference(*vals)
            ok = rel > NOISE
            shown += f" ({rel:.0%})"
        else:
            inside = min(vals[0], vals[2]) < vals[1] < max(vals[0], vals[2])
            ok = inside if claim.kind == "between" else not inside
        holds &= ok
        parts.append(f"{m} {shown}{'' if ok else ' ✗'}")
    return holds, "; ".join(parts)


class Claims(Check):
    name = "claims"

    def plan(self, context):
        """The claims whose cases are all among the seed cases of the run."""
        claims = [c for c in CLAIMS if set(c.cases) <= set(context.seed)]
        return Planned([], claims)

    def evaluate(self, planned, results):
        out = []
        for claim in planned.data:
            for engine in results.context.engines:
                values = {c: results.measured.get((c, engine), {}) for c in claim.cases}
                holds, detail = evaluate_claim(claim, values)
                if parse_engine(engine)[0] in CHECKED_CLAIM_ENGINES:
                    status = "pass" if holds else "fail" if holds is False else "error"
                else:
                    status = "info"
                verdict = {True: "holds", False: "does not hold", None: "not measured"}[holds]
                out.append({"claim": claim.text, "engine": engine, "status": status, "verdict": verdict,
                            "detail": detail})
        failed = [Failure(f"FAIL claim [{c['engine']}]: {c['claim']}: {c['detail']}", HEADING)
                  for c in out if c["status"] in ("fail", "error")]
        return Found(verdicts=[c["status"] for c in out], failures=failed, data=out)

    def section(self, found, page):
        claims, doc = found.data, page.doc
        doc.h(2, HEADING)
        doc.p("The seed's findings as measured claims, claim × engine. The verdicts of "
              f"{' and '.join(CHECKED_CLAIM_ENGINES)} are checked (yade-levelset: the core's law on "
              "true shapes; green when the claim holds, red when not), the other engines' reported (grey); "
              "hover a cell for the measured values (per case, in the claim's order). "
              f"'differ' needs a relative difference above {NOISE:.0%}.")
        engines = list(dict.fromkeys(c["engine"] for c in claims))
        got = {(c["claim"], c["engine"]): c for c in claims}
        rows = []
        for text in dict.fromkeys(c["claim"] for c in claims):
            cells = [text]
            for e in engines:
                c = got[(text, e)]
                checked = c["status"] != "info"
                cells.append(Cell(c["verdict"], status=c["status"],
                                  title=f"{'checked' if checked else 'reported'}: {c['detail']}"))
            rows.append(cells)
        doc.table(["claim"] + engines, rows)
        values = Doc()
        values.table(HEAD, _lines(claims))
        doc.details("the measured values, claim by claim", values)

    def tables(self, found):
        return {"claims.csv": (HEAD, _lines(found.data))}


def _lines(claims: list[dict]) -> list[list]:
    return [[c["claim"], c["engine"], c["verdict"], c["status"], c["detail"]] for c in claims]


CHECK = Claims()
