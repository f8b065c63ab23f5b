"""Table-driven: every bad scenario in tests/data/bad/ gives exit 2, one clear line, no file."""

from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from erosion_cli.cli.app import app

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
    fragments = expected["fragment"] if isinstance(expected["fragment"], list) else [expected["fragment"]]
    for fragment in fragments:
        assert fragment in result.stderr
    assert name in result.stderr  # the file is named
    assert "Traceback" not in result.output
    # Besides the errors, stderr may announce a stage that started ("designing the tube ...").
    lines = [line for line in result.stderr.strip().splitlines() if not line.endswith(" ...")]
    assert len(lines) == expected["lines"] if "lines" in expected else 1 <= len(lines) <= 3
    assert all(line.startswith("error: ") for line in lines)  # one problem per line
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


@pytest.mark.parametrize("command", ["validate", "plot"])
def test_result_files_that_are_not_usable(command, tmp_path, solved_paper):
    import h5py

    _, good = solved_paper["unicycle"]
    cases = {}
    cases["junk.h5"] = (b"\x89HDF junk", "not a readable HDF5 file")
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f.attrs["format"] = "someone-else"
    cases["other.h5"] = (other.read_bytes(), "not an erosion result file")
    newer = tmp_path / "newer.h5"
    newer.write_bytes(good.read_bytes())
    with h5py.File(newer, "r+") as f:
        f.attrs["format_version"] = 2
    cases["newer.h5"] = (newer.read_bytes(), "layout version 2")
    truncated = tmp_path / "truncated.h5"
    truncated.write_bytes(good.read_bytes())
    with h5py.File(truncated, "r+") as f:
        del f["nominal"]
    cases["truncated.h5"] = (truncated.read_bytes(), "incomplete")
    cases["cut.h5"] = (good.read_bytes()[:4096], "not a readable HDF5 file")
    for name, (content, fragment) in cases.items():
        path = tmp_path / f"case_{name}"
        path.write_bytes(content)
        args = [command, str(path)] + (["-o", str(tmp_path / "figs")] if command == "plot" else ["-n", "100"])
        result = runner.invoke(app, args)
        assert result.exit_code == 2, (name, result.output)
        assert fragment in result.stderr, (name, result.stderr)
        assert "Traceback" not in result.output
        assert path.read_bytes() == content  # never modified
    assert not (tmp_path / "figs").exists() or not any((tmp_path / "figs").iterdir())


@pytest.mark.parametrize("command", ["check", "solve", "tube", "compare"])
def test_a_region_without_tracking_errors_is_refused_by_every_command(command, tmp_path):
    # Left out, the sampled rate would use x_ref = x and the OCP would drop the region constraint.
    path = BAD / "reference_error_missing.yaml"
    args = [command, str(path)] + (["-o", str(tmp_path / "never.h5")] if command == "solve" else [])
    result = runner.invoke(app, args)
    assert result.exit_code == 2, result.output
    assert f"{path}:45:7: tube.rate.region.reference_error: required" in result.stderr
    assert list(tmp_path.iterdir()) == []


def test_a_region_without_tracking_errors_is_accepted_when_the_law_ignores_the_reference(tmp_path):
    data = yaml.safe_load((BAD / "reference_error_missing.yaml").read_text())
    data["feedback"] = {"type": "none"}
    data["obstacles"], data["workspace"] = [], None  # the open loop's tube is wider
    data["tube"]["rate"]["region"]["state"].update(lower=[-2.0, -2.0, -3.2], upper=[4.0, 4.0, 3.2])  # and fits here
    path = tmp_path / "open_loop.yaml"
    path.write_text(yaml.safe_dump(data))
    result = runner.invoke(app, ["check", str(path)])
    assert result.exit_code == 0, result.output
    assert "ESTIMATE" in result.stdout
