"""Table-driven: every bad scenario in tests/data/bad/ gives exit 2, one clear line, no file."""

from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from erosion_cli.cli import app

BAD = Path(__file__).parent / "data" / "bad"
CASES = yaml.safe_load((BAD / "cases.yaml").read_text())
runner = CliRunner()


def test_every_corpus_file_has_an_expectation():
    files = {p.name for p in BAD.iterdir() if p.name != "cases.yaml"}
    assert files == set(CASES)


@pytest.mark.parametrize("name", sorted(CASES))
def test_bad_scenario(name, tmp_path):
    expected = CASES[name]
    out = tmp_path / "never.h5"
    result = runner.invoke(app, ["solve", str(BAD / name), "-o", str(out)])
    assert result.exit_code == expected["exit"], result.output
    assert expected["fragment"] in result.stderr
    assert name in result.stderr  # the file is named
    assert "Traceback" not in result.output
    assert 1 <= len(result.stderr.strip().splitlines()) <= 3
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


def test_missing_file_and_directory(tmp_path):
    for target, fragment in ((tmp_path / "absent.yaml", "no such file"), (tmp_path, "is a directory")):
        result = runner.invoke(app, ["solve", str(target), "-o", str(tmp_path / "o.h5")])
        assert result.exit_code == 2 and fragment in result.stderr
    assert not (tmp_path / "o.h5").exists()


def test_existing_output_is_left_alone_on_bad_input(tmp_path):
    out = tmp_path / "old.h5"
    out.write_bytes(b"keep me")
    result = runner.invoke(app, ["solve", str(BAD / "nan.yaml"), "-o", str(out), "--overwrite"])
    assert result.exit_code == 2
    assert out.read_bytes() == b"keep me"
