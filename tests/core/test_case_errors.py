"""Every bad-input class of a case file: exit status 2, the file and field named, no output left behind."""

import textwrap

import pytest

from edem.cli import main

GOOD = textwrap.dedent("""\
    name = "good"
    description = "a circle above a floor"
    duration = 0.001
    dt = 1.0e-6

    [contact]
    stiffness = 1.0e7
    restitution = 0.8

    [[walls]]
    point = [0.0, 0.0]
    normal = [0.0, 1.0]

    [[bodies]]
    shape = "circle"
    a = 0.01
    density = 2650.0
    position = [0.0, 0.05]
    """)

BAD = {
    "missing field": (GOOD.replace("duration = 0.001\n", ""), "duration", "missing field"),
    "unknown field": (
        GOOD.replace("duration = 0.001", "duration = 0.001\ncolour = 1"),
        "colour",
        "unknown field",
    ),
    "wrong type": (GOOD.replace("duration = 0.001", 'duration = "long"'), "duration", "must be a number"),
    "vector type": (GOOD.replace("position = [0.0, 0.05]", "position = [0.0]"), "bodies[0].position", "two"),
    "non-positive size": (GOOD.replace("a = 0.01", "a = 0.0"), "bodies[0].a", "must be positive"),
    "non-positive density": (
        GOOD.replace("density = 2650.0", "density = -1.0"),
        "bodies[0].density",
        "positive",
    ),
    "restitution above 1": (
        GOOD.replace("restitution = 0.8", "restitution = 1.5"),
        "contact.restitution",
        "(0, 1]",
    ),
    "restitution zero": (
        GOOD.replace("restitution = 0.8", "restitution = 0.0"),
        "contact.restitution",
        "(0, 1]",
    ),
    "NaN": (GOOD.replace("stiffness = 1.0e7", "stiffness = nan"), "contact.stiffness", "finite"),
    "unknown shape": (
        GOOD.replace('shape = "circle"', 'shape = "triangle"'),
        "bodies[0].shape",
        "must be one of",
    ),
    "zero wall normal": (
        GOOD.replace("normal = [0.0, 1.0]", "normal = [0.0, 0.0]"),
        "walls[0].normal",
        "zero length",
    ),
    "dt above limit": (GOOD.replace("dt = 1.0e-6", "dt = 1.0e-3"), "dt", "stability limit"),
    "overlap at start": (
        GOOD
        + textwrap.dedent("""
        [[bodies]]
        shape = "circle"
        a = 0.01
        density = 2650.0
        position = [0.015, 0.05]
        """),
        "bodies[0] and bodies[1]",
        "overlap",
    ),
    "inside a wall": (
        GOOD.replace("position = [0.0, 0.05]", "position = [0.0, 0.005]"),
        "bodies[0].position",
        "inside wall",
    ),
    "rectangle with a body": (
        GOOD
        + textwrap.dedent("""
        [[bodies]]
        shape = "rectangle"
        a = 0.01
        b = 0.005
        density = 2650.0
        position = [0.1, 0.05]
        """),
        "bodies[1] and bodies[0]",
        "rectangle",
    ),
    "bad damping mass": (
        GOOD.replace("restitution = 0.8", 'restitution = 0.8\ndamping_mass = "heavy"'),
        "contact.damping_mass",
        "must be one of",
    ),
    "bad wall point": (
        GOOD.replace("restitution = 0.8", 'restitution = 0.8\nwall_point = "surface"'),
        "contact.wall_point",
        "must be one of",
    ),
    "bad impacts": (GOOD.replace("[contact]", 'impacts = "some"\n[contact]'), "impacts", "must be one of"),
    "not TOML": ("duration = = 1", "file", "not valid TOML"),
    "no bodies": (GOOD.split("[[bodies]]")[0], "bodies", "no bodies"),
    "circle with b": (GOOD.replace("a = 0.01", "a = 0.01\nb = 0.02"), "bodies[0].b", "circle"),
}


def assert_refused(label, text, field, problem, tmp_path, capsys):
    """``edem run`` of the case ``text`` is exit status 2, one line naming the file, ``field`` and
    ``problem``, and writes nothing."""
    path = tmp_path / "case.toml"
    path.write_text(text)
    status = main(["run", str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    print(label, "->", status, err.strip())
    assert status == 2 and err.count("\n") == 1
    assert f"{path}: {field}: " in err and problem in err
    assert list(tmp_path.iterdir()) == [path]


@pytest.mark.parametrize("label", sorted(BAD))
def test_bad_input(label, tmp_path, capsys):
    assert_refused(label, *BAD[label], tmp_path, capsys)


def test_bad_csv_bodies(tmp_path, capsys):
    (tmp_path / "bodies.csv").write_text(
        "shape,a,b,density,x,y,angle,vx,vy,spin\nellipse,0.01,0.005,2650,0,x,0,0,0,0\n"
    )
    path = tmp_path / "case.toml"
    path.write_text('bodies_csv = "bodies.csv"\n' + GOOD.split("[[bodies]]")[0])
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    print(err)
    assert "bodies.csv" in err and "line 2: y" in err and "not a number" in err


def test_unknown_engine(tmp_path, capsys):
    path = tmp_path / "case.toml"
    path.write_text(GOOD)
    assert main(["run", str(path), "--engine", "lammps", "--out", str(tmp_path / "out")]) == 2
    assert "unknown engine" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_good_case_runs(tmp_path):
    path = tmp_path / "case.toml"
    path.write_text(GOOD)
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 0
    assert (tmp_path / "out" / "trajectory.csv").exists() and (tmp_path / "out" / "summary.json").exists()


CSV_HEADER = "shape,a,b,density,x,y,angle,vx,vy,spin"
CSV_BAD = {
    "header only": (CSV_HEADER + "\n", "rows", "no rows"),
    "unknown column": (CSV_HEADER + ",colour\ncircle,0.01,,2650,0,0.05,0,0,0,0,red\n", "header",
                       "unknown column 'colour'"),
    "repeated column": (CSV_HEADER + ",a\ncircle,0.01,,2650,0,0.05,0,0,0,0,1\n", "header", "more than once"),
    "row too short": (CSV_HEADER + "\ncircle,0.01,,2650,0,0.05,0,0,0\n", "line 2", "9 fields"),
    "NaN typed": (CSV_HEADER + "\ncircle,0.01,,2650,0,0.05,nan,0,0,0\n", "line 2: angle", "finite"),
    "empty file": ("", "header", "empty file"),
    "not UTF-8": (CSV_HEADER + "\ncircle,0.01,,2650,0,0.05,0,0,0,0 # caf\xe9\n", "file", "not UTF-8 text"),
    "circle with b": (CSV_HEADER + "\ncircle,0.01,-7,2650,0,0.05,0,0,0,0\n", "line 2: b", "circle has only"),
    "angle out of range": (CSV_HEADER + "\ncircle,0.01,,2650,0,0.05,1e20,0,0,0\n", "line 2: angle",
                           "outside"),
    "density out of range": (CSV_HEADER + "\ncircle,0.01,,1e-322,0,0.05,0,0,0,0\n", "line 2: density",
                             "outside"),
    "position out of range": (CSV_HEADER + "\ncircle,0.01,,2650,0,1e300,0,0,0,0\n", "line 2: position",
                              "outside"),
    "long cell, not a number": (CSV_HEADER + "\ncircle,0.01,,2650," + "7" * 100_000 + "x,0.05,0,0,0,0\n",
                                "line 2: x", "(100001 characters)"),
}


@pytest.mark.parametrize("label", sorted(CSV_BAD))
def test_bad_csv_file(label, tmp_path, capsys):
    text, field, problem = CSV_BAD[label]
    (tmp_path / "bodies.csv").write_bytes(text.encode("latin-1"))
    path = tmp_path / "case.toml"
    path.write_text('bodies_csv = "bodies.csv"\n' + GOOD.split("[[bodies]]")[0])
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    print(label, "->", err.strip())
    assert "bodies.csv" in err and f": {field}: " in err and problem in err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_csv_with_bom_and_any_column_order(tmp_path):
    """What spreadsheets write: a UTF-8 byte-order mark before the header; columns in another order."""
    (tmp_path / "bodies.csv").write_bytes(
        "\ufeffx,y,shape,a,b,density,angle,vx,vy,spin\n0.0,0.05,circle,0.01,,2650,,,,\n".encode()
    )
    path = tmp_path / "case.toml"
    path.write_text('bodies_csv = "bodies.csv"\n' + GOOD.split("[[bodies]]")[0])
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 0
    from edem._case import load_case

    body = load_case(path).bodies[0]
    print(body)
    assert body.position == (0.0, 0.05) and body.shape.a == body.shape.b == 0.01 and body.spin == 0.0
