"""Names renamed in the harness's options answer with the new name: ``edem validate --engines`` naming the
core's readable loop by its old name, ``edem-reference``, is a usage error (exit status 2) naming
``edem-readable``."""

from edem.cli import main


def test_validate_names_the_new_name_of_the_readable_engine(capsys, tmp_path):
    out = tmp_path / "r"
    assert main(["validate", "--quick", "--engines", "edem,edem-reference", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    print(err)
    assert "--engines: 'edem-reference' was renamed: the engine is now called 'edem-readable'" in err
    assert not out.exists()
