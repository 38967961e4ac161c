"""The input edges, each once a traceback or a silent wrong result: numbers beyond float64 or
Python's limits, magnitudes whose masses, inertias or contact times overflow or underflow, walls that cannot
be normalised or that coincide, sinks that reinsert into each other, a dt above the duration, case files
with a byte-order mark or in UTF-16, paths that are not regular files. Each is now one line, exit status 2,
naming the file and the field, and nothing written."""

import math
import os
import socket
import subprocess
import sys
import time

import pytest

from edem._case import CASE_FILE_LIMIT, POSITIVE, SIZE, case_from_dict, load_case
from edem._compiled import run_compiled
from edem._timestep import default_dt, omega_max, stability_limit
from edem.cli import main
from tests.core.test_case_errors import GOOD, assert_refused

BIG = "1" + "0" * 400
"""A 401-digit integer: valid TOML, too large for a float (once an OverflowError)."""
FLOOR = "[[walls]]\npoint = [0.0, 0.0]\nnormal = [0.0, 1.0]\n"


def _wall(text: str) -> str:
    """GOOD with its floor replaced by ``text`` (one or more [[walls]] tables)."""
    return GOOD.replace(FLOOR, text)


def _sinks(*tables: str) -> str:
    return GOOD + "".join(f"\n[[sinks]]\n{t}\n" for t in tables)


def _segment(start, end) -> str:
    return f"[[walls]]\nstart = {list(start)}\nend = {list(end)}\n"


BAD = {
    # numbers beyond float64, beyond Python's integer text, nested beyond its recursion
    "duration of 401 digits": (GOOD.replace("duration = 0.001", f"duration = {BIG}"), "duration",
                               "too large for a float"),
    "position of 401 digits": (GOOD.replace("position = [0.0, 0.05]", f"position = [0.0, {BIG}]"),
                               "bodies[0].position", "too large for a float"),
    "sink region of 401 digits": (_sinks(f"region = [0.0, -1.0, 1.0, {BIG}]"), "sinks[0].region",
                                  "too large for a float"),
    "wall friction of 401 digits": (_wall(FLOOR + f"friction = {BIG}\n"), "walls[0].friction",
                                    "too large for a float"),
    "duration of 5000 digits": (GOOD.replace("duration = 0.001", "duration = " + "9" * 5000), "file",
                                "integer too long"),
    "arrays nested 5000 deep": (GOOD + "deep = " + "[" * 5000 + "]" * 5000 + "\n", "file",
                                "nested too deeply"),
    # magnitudes whose derived quantities overflow or underflow
    "density 1e-322 (mass 0)": (GOOD.replace("density = 2650.0", "density = 1e-322"), "bodies[0].density",
                                "outside [1e-100, 1e+100]"),
    "circle a = 1e-160 (1/m inf)": (GOOD.replace("a = 0.01", "a = 1e-160"), "bodies[0].a", "outside [1e-12"),
    "circle a = 5e-324": (GOOD.replace("a = 0.01", "a = 5e-324"), "bodies[0].a", "outside [1e-12"),
    "ellipse a = 1e300 at 2e300 (mass inf)": (
        GOOD.replace('shape = "circle"\na = 0.01', 'shape = "ellipse"\na = 1e300\nb = 5e299')
        .replace("[0.0, 0.05]", "[0.0, 2e300]"), "bodies[0].a", "outside [1e-12, 1e+12] m"),
    "stiffness 1e308 (T_c 0)": (GOOD.replace("stiffness = 1.0e7", "stiffness = 1e308"), "contact.stiffness",
                                "outside"),
    "k_t = ratio × k_n overflows": (GOOD.replace("restitution = 0.8", "restitution = 0.8\n"
                                                 "tangential_stiffness_ratio = 1e95"),
                                    "contact.tangential_stiffness_ratio", "k_t"),
    "duration 5e-324 (default dt 0)": (GOOD.replace("duration = 0.001", "duration = 5e-324")
                                       .replace("dt = 1.0e-6\n", ""), "duration", "outside"),
    "angle 1e20 degrees": (GOOD.replace("density = 2650.0", "density = 2650.0\nangle = 1e20"),
                           "bodies[0].angle", "no angle is left"),
    "angle 1e300 degrees": (GOOD.replace("density = 2650.0", "density = 2650.0\nangle = 1e300"),
                            "bodies[0].angle", "outside [-1e+06, 1e+06]°"),
    # walls beyond the range (a NaN normal, an infinite length: the body fell through the floor)
    "wall point 1e308": (GOOD.replace("point = [0.0, 0.0]", "point = [0.0, 1e308]"), "walls[0].point",
                         "outside"),
    "segment from -1.7e308 to 1.7e308": (_wall(_segment([-1.7e308, 0.0], [1.7e308, 0.0])), "walls[0].start",
                                         "outside"),
    # walls that coincide: each acts, the floor twice as stiff, dt that of one
    "two copies of the floor": (_wall(FLOOR * 2), "walls[1]", "coincides with walls[0]"),
    "100 copies of the floor": (_wall(FLOOR * 100), "walls[1]", "coincides with walls[0]"),
    "the floor again by another point and a longer normal": (
        _wall(FLOOR + "[[walls]]\npoint = [3.0, 0.0]\nnormal = [0.0, 2.5]\n"), "walls[1]",
        "same line and side"),
    "the floor again 1e-7 m lower": (_wall(FLOOR + "[[walls]]\npoint = [0.0, -1e-7]\nnormal = [0.0, 1.0]\n"),
                                     "walls[1]", "coincides with walls[0]"),
    "a segment twice, once reversed": (_wall(_segment([-1, 0], [1, 0]) + _segment([1, 0], [-1, 0])),
                                       "walls[1]", "segments along one line"),
    "a segment on the floor's line": (_wall(FLOOR + _segment([-1, 0], [1, 0])), "walls[1]",
                                      "a segment on the infinite wall's line"),
    "collinear segments overlapping": (_wall(_segment([-1, 0], [0.5, 0]) + _segment([0.2, 0], [2, 0])),
                                       "walls[1]", "segments along one line"),
    # sinks reinserting into each other's region: a body passed to and fro at every step
    "two sinks reinserting into each other": (
        _sinks("region = [1.0, 0.0, 2.0, 1.0]\nreinsert_region = [3.0, 0.2, 4.0, 1.0]",
               "region = [3.0, 0.0, 4.0, 1.0]\nreinsert_region = [1.0, 0.2, 2.0, 1.0]"),
        "sinks[0].reinsert_region", "meets the region of sinks[1]"),
    # a dt above the duration: 'duration = 0.001' simulated to t = 0.005
    "dt five times the duration": (GOOD.replace("dt = 1.0e-6", "dt = 0.005").replace("stiffness = 1.0e7",
                                                                                     "stiffness = 1.0"),
                                   "dt", "longer than the duration"),
}


@pytest.mark.parametrize("label", sorted(BAD))
def test_bad_edge_input(label, tmp_path, capsys):
    assert_refused(label, *BAD[label], tmp_path, capsys)


def test_accepted_edges_next_to_the_refused(tmp_path):
    """What the checks must let through: segments meeting end to end, two floors 1 mm apart (walls coincide
    within 10⁻³ of the smallest half-size, 1e-5 m here), a roof over the floor, two sinks reinserting into
    one region that neither takes from."""
    cases = {
        "segments end to end": _wall(_segment([-1, 0], [0, 0]) + _segment([0, 0], [1, 0])),
        "two floors 1 mm apart": _wall(FLOOR + "[[walls]]\npoint = [0.0, -0.001]\nnormal = [0.0, 1.0]\n"),
        "a roof over the floor": _wall(FLOOR + "[[walls]]\npoint = [0.0, 1.0]\nnormal = [0.0, -1.0]\n"),
        "sinks apart": _sinks("region = [1.0, 0.0, 2.0, 1.0]\nreinsert_region = [3.0, 0.2, 4.0, 1.0]",
                              "region = [5.0, 0.0, 6.0, 1.0]\nreinsert_region = [3.0, 0.2, 4.0, 1.0]"),
    }
    for label, text in cases.items():
        path = tmp_path / "case.toml"
        path.write_text(text)
        case = load_case(path)
        print(label, "->", len(case.walls), "walls,", len(case.sinks), "sinks")


def test_a_normal_that_overflows_when_normalised_is_normalised():
    """normal = [1.7e308, 1.7e308]: its length overflowed, the normal became NaN, no contact and the body fell
    through the 45° wall. Now it is the unit normal, and a body dropped onto the wall bounces off it."""
    body = {"shape": "circle", "a": 0.01, "density": 2650.0, "position": [0.0, 0.02]}
    data = {"duration": 0.1, "contact": {"stiffness": 1e6, "restitution": 0.8}, "bodies": [body],
            "walls": [{"point": [0.0, 0.0], "normal": [1.7e308, 1.7e308]}]}
    case = case_from_dict(data)
    result = run_compiled(case)
    x, y = result.trajectory["x"][-1], result.trajectory["y"][-1]
    print(f"normal {case.walls[0].normal}, {len(result.impacts)} impacts, end at ({x:.3f}, {y:.3f}),"
          f" {(x + y) / math.sqrt(2):.3f} m from the wall's line")
    assert case.walls[0].normal == pytest.approx((math.sqrt(0.5), math.sqrt(0.5)), rel=1e-15)
    assert len(result.impacts) >= 1 and x + y > 0
    tiny = case_from_dict({**data, "walls": [{"point": [0.0, 0.0], "normal": [5e-324, 5e-324]}]})
    print("normal [5e-324, 5e-324] ->", tiny.walls[0].normal)
    assert tiny.walls[0].normal == pytest.approx((math.sqrt(0.5), math.sqrt(0.5)), rel=1e-15)


def test_range_corners_keep_mass_inertia_and_dt_finite():
    """Every corner of the ranges (half-sizes 1e-12 and 1e12 m, densities and stiffnesses 1e-100 and 1e100,
    circles, ellipses of aspect ratio up to 1e24, rectangles, on a floor) gives a mass, an inertia, ω_max,
    a stability limit and a default dt that are normal positive float64 numbers: the promise of
    edem._case.POSITIVE."""
    seen = {"mass": [], "inertia": [], "omega": [], "limit": [], "dt": []}
    for a in (SIZE.low, SIZE.high):
        for b in (SIZE.low, SIZE.high):
            for shape in ("circle", "ellipse", "rectangle"):
                if shape == "circle" and b != a:
                    continue
                for density in (POSITIVE.low, POSITIVE.high):
                    for stiffness in (POSITIVE.low, POSITIVE.high):
                        body = {"shape": shape, "a": a, "density": density, "position": [0.0, b]}
                        if shape != "circle":
                            body["b"] = b
                        case = case_from_dict({
                            "duration": POSITIVE.low, "bodies": [body],
                            "contact": {"stiffness": stiffness, "restitution": 1e-300},
                            "walls": [{"point": [0.0, 0.0], "normal": [0.0, 1.0]}]})
                        values = {"mass": case.bodies[0].mass, "inertia": case.bodies[0].inertia,
                                  "omega": omega_max(case), "limit": stability_limit(case),
                                  "dt": default_dt(case)}
                        for name, value in values.items():
                            seen[name].append(value)
                            assert math.isfinite(value) and value >= sys.float_info.min, (name, value, body)
    for name, values in seen.items():
        print(f"{name}: {min(values):.3g} .. {max(values):.3g}")


def test_default_dt_is_at_most_a_thousandth_of_the_duration():
    """The default dt never exceeds the duration (a case's own dt above it is refused, see BAD)."""
    for duration in (1e-9, 1e-6, 1e-3, 1.0, 100.0):
        case = case_from_dict({"duration": duration, "contact": {"stiffness": 1.0, "restitution": 0.5},
                               "bodies": [{"shape": "circle", "a": 0.01, "density": 2650.0,
                                           "position": [0.0, 0.0]}]})
        print(f"duration {duration:g} s: default dt {default_dt(case):.3g} s")
        assert default_dt(case) <= duration / 1000


def test_a_case_file_with_a_utf8_bom_runs_like_one_without(tmp_path, capsys):
    """Notepad writes a UTF-8 byte-order mark; the bodies CSV took one, the case file did not."""
    plain, bom = tmp_path / "plain.toml", tmp_path / "bom.toml"
    plain.write_text(GOOD)
    bom.write_bytes(b"\xef\xbb\xbf" + GOOD.encode())
    assert main(["run", str(bom), "--out", str(tmp_path / "out")]) == 0
    print(capsys.readouterr().out.strip())
    assert load_case(bom).bodies == load_case(plain).bodies
    utf16 = tmp_path / "utf16.toml"
    utf16.write_bytes(GOOD.encode("utf-16"))
    assert main(["run", str(utf16), "--out", str(tmp_path / "o16")]) == 2
    err = capsys.readouterr().err
    print(err.strip())
    assert f"{utf16}: file: UTF-16 text: save it as UTF-8" in err


LOAD_EACH = """
import resource, sys
resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30))
from edem._case import load_case
from edem._errors import CaseError
for path in sys.argv[1:]:
    try:
        load_case(path)
        print("loaded", path)
    except CaseError as exc:
        print(exc)
    sys.stdout.flush()
"""
"""Load each case named, printing its error, in a process of at most 2 GiB (the old reader ran /dev/zero
until its memory ran out)."""


def test_paths_that_are_not_regular_files_are_refused_before_reading(tmp_path):
    """A FIFO nobody writes to (the read hung forever), /dev/zero (read until out of memory), /dev/null, a
    socket: as the case file or as its bodies_csv, refused at once, saying what the path is."""
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    with socket.socket(socket.AF_UNIX) as sock:
        sock.bind(str(tmp_path / "sock.toml"))
    cases = {str(fifo): "is not a regular file (a FIFO)", "/dev/zero": "(a character device)",
             "/dev/null": "(a character device)", str(tmp_path / "sock.toml"): "(a socket)"}
    head = GOOD.split("[[bodies]]")[0]
    for name, target in (("fifo", fifo), ("zero", "/dev/zero"), ("sock", tmp_path / "sock.toml")):
        path = tmp_path / f"csv_{name}.toml"
        path.write_text(f'bodies_csv = "{target}"\n' + head)
        cases[str(path)] = "bodies_csv: "
    start = time.monotonic()
    out = subprocess.run([sys.executable, "-c", LOAD_EACH, *cases], capture_output=True, text=True,
                         timeout=120, cwd=tmp_path)
    print(f"{time.monotonic() - start:.2f} s\n{out.stdout}{out.stderr}")
    assert out.returncode == 0 and not out.stderr
    lines = out.stdout.splitlines()
    assert len(lines) == len(cases)
    for line, (path, words) in zip(lines, cases.items(), strict=True):
        assert line.startswith(f"{path}: ") and words in line and "is not a regular file" in line


def test_a_case_file_above_the_size_limit_is_refused(tmp_path, capsys):
    path = tmp_path / "huge.toml"
    with open(path, "wb") as fh:
        fh.truncate(CASE_FILE_LIMIT + 1)  # sparse: no disk used
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    print(err.strip())
    assert f"{path}: file: larger than 64 MB" in err


def test_bodies_csv_names_that_cannot_be_files(tmp_path, capsys):
    """A 300-character name (ENAMETOOLONG, once a traceback) and a NUL character."""
    head = GOOD.split("[[bodies]]")[0]
    for name, words in (("c" * 300 + ".csv", "File name too long"), ("\\u0000", "NUL character")):
        path = tmp_path / "case.toml"
        path.write_text(f'bodies_csv = "{name}"\n' + head)
        assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
        err = capsys.readouterr().err
        print(err.strip()[:200])
        assert f"{path}: bodies_csv: " in err and words in err and err.count("\n") == 1


CSV_PEAK = """
import sys, tracemalloc
import edem._geometry, edem._timestep  # the loader's imports, not traced
from edem._case import load_case
tracemalloc.start()
case = load_case(sys.argv[1])
print(len(case.bodies), tracemalloc.get_traced_memory()[1])
"""


def test_csv_memory_is_bounded_by_the_file_not_its_longest_cell(tmp_path):
    """5,001 rows, the last with a valid 131,000-character number: a 0.34 MB file once took 5 GB (every column
    a fixed-width string array as wide as its longest cell). Peak traced memory of the load, in a process
    of its own."""
    rows = [f"circle,0.001,,2650,{0.003 * (k % 70):.3f},{0.01 + 0.003 * (k // 70):.3f},,,,"
            for k in range(5000)]
    rows.append("circle,0.001,,2650,0." + "0" * 130_990 + "1,0.5,,,,")
    (tmp_path / "bodies.csv").write_text("shape,a,b,density,x,y,angle,vx,vy,spin\n" + "\n".join(rows) + "\n")
    path = tmp_path / "case.toml"
    path.write_text('bodies_csv = "bodies.csv"\n' + GOOD.split("[[bodies]]")[0])
    size = (tmp_path / "bodies.csv").stat().st_size
    start = time.monotonic()
    out = subprocess.run([sys.executable, "-c", CSV_PEAK, str(path)], capture_output=True, text=True,
                         timeout=300, check=True)
    bodies, peak = map(int, out.stdout.split())
    print(f"{bodies} bodies from a {size / 1e6:.2f} MB CSV: peak {peak / 1e6:.1f} MB traced "
          f"({peak / size:.0f} × the file) in {time.monotonic() - start:.2f} s")
    assert bodies == 5001 and peak < 40 * size
