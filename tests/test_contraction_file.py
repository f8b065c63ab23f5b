"""``/contraction`` in the result file: a boolean ``certified`` for every method, details that read back as they
were written, refused collisions and old files; and the whole ``Result`` through ``save`` and ``load_result``."""

from __future__ import annotations

import dataclasses

import h5py
import numpy as np
import pytest

from erosion_cli.report import wording as report
from erosion_cli.tube.contraction import Contraction
from erosion_cli.errors import InputError
from erosion_cli.io.results import CONTRACTION_FIELDS, load_result
from erosion_cli.scenario.schema import parse_scenario
from erosion_cli.pipeline.solving import run_solve

from .conftest import scenario_dict, with_paper_box
from .same import differences


def _declared() -> dict:
    data = scenario_dict("double_integrator_3d.yaml")
    data["horizon"]["intervals"] = 60
    data["tube"]["rate"] = {"method": "declared", "value": -0.5}
    return data


def _sampled() -> dict:
    """The expression unicycle (string parameters in /closed_loop) with a sampled rate over its region."""
    data = with_paper_box(scenario_dict("unicycle_expr.yaml"))  # on 60 intervals auto finds no box
    data["horizon"]["intervals"] = 60
    data["tube"]["rate"] = {"method": "sampled", "samples": 2000, "seed": 3, "region": data["tube"]["rate"]["region"]}
    return data


def _synthesized() -> dict:
    data = scenario_dict("double_integrator_3d_synth.yaml")
    data["horizon"]["intervals"] = 100
    return data


@pytest.fixture(scope="module")
def solved_methods(solved_paper, tmp_path_factory):
    """Every contraction method solved and saved: {label: (result, path)} (lmi and interval from conftest)."""
    import yaml

    folder = tmp_path_factory.mktemp("methods")
    out = {"lmi": solved_paper["double_integrator_3d"], "interval": solved_paper["unicycle"]}
    for label, data in (("declared", _declared()), ("sampled", _sampled()), ("synthesized", _synthesized())):
        result = run_solve(parse_scenario(yaml.safe_dump(data)))
        path = folder / f"{label}.h5"
        result.save(path, overwrite=False)
        out[label] = (result, path)
    return out


EXPECTED = {"lmi": ("lmi", True), "interval": ("interval", True), "declared": ("declared", False),
            "sampled": ("sampled", False), "synthesized": ("lmi", True)}


@pytest.mark.parametrize("label", list(EXPECTED))
def test_certified_is_a_boolean_for_every_method(solved_methods, label):
    result, path = solved_methods[label]
    method, certified = EXPECTED[label]
    assert result.contraction.method == method and result.contraction.certified is certified
    with h5py.File(path, "r") as f:
        attrs = f["contraction"].attrs
        assert isinstance(attrs["certified"], np.bool_) and bool(attrs["certified"]) is certified
        assert attrs["method"] == method and attrs["rate"] == result.contraction.rate
        if method == "interval":
            # The region's bound has its own attribute: the rate is that bound, or a rate along the plan that the
            # accepted plan's own check covers (never above the region's).
            assert isinstance(attrs["certified_bound"], np.float64) and attrs["certified_bound"] == attrs["region_rate"]
            if attrs["rate_basis"] == "region":
                assert attrs["certified_bound"] == attrs["rate"]
            else:
                accepted = list(attrs["plan_rates_solved"]).index(attrs["rate"])
                assert attrs["plan_rates_certified"][accepted] <= attrs["rate"] < attrs["certified_bound"]
        if method == "lmi":
            assert attrs["rate"] == attrs["measure_raw"] + attrs["rounding_allowance"]


@pytest.mark.parametrize("label", list(EXPECTED))
def test_the_whole_result_reads_back_as_it_was_solved(solved_methods, label):
    result, path = solved_methods[label]
    back = load_result(path)
    assert differences(result, back) == []
    # Every detail with its exact type (the comparison above counts numpy scalars as Python ones).
    solved, stored = result.contraction.details, back.contraction.details
    assert list(stored) == list(solved)
    assert {k: type(v) for k, v in stored.items()} == {k: type(v) for k, v in solved.items()}
    assert report.rate_detail_lines(back.contraction) == report.rate_detail_lines(result.contraction)
    assert report.solve_summary(back)[:4] == report.solve_summary(result)[:4]


def test_the_comparison_sees_a_changed_detail_type_and_a_changed_array(solved_methods):
    result, path = solved_methods["interval"]
    c = result.contraction
    boxes = c.details["boxes"]
    changed = dataclasses.replace(c, details={**c.details, "boxes": float(boxes)})
    assert differences(c, changed) == [f"result.details['boxes']: int {boxes!r} against float {float(boxes)!r}"]
    metric = c.metric.copy()
    metric[0, 0] = np.nextafter(metric[0, 0], 2.0)
    assert differences(c, dataclasses.replace(c, metric=metric)) == ["result.metric: values differ (largest "
                                                                     f"difference {metric[0, 0] - c.metric[0, 0]:.3g})"]


@pytest.mark.parametrize("key", CONTRACTION_FIELDS)
def test_a_detail_named_like_a_field_is_refused_when_written(solved_paper, tmp_path, key):
    result, _ = solved_paper["unicycle"]
    c = result.contraction
    clashing = dataclasses.replace(result, contraction=dataclasses.replace(c, details={**c.details, key: 0.0}))
    target = tmp_path / "clash.h5"
    with pytest.raises(ValueError, match=f"contraction details \\['{key}'\\]"):
        clashing.save(target)
    assert not target.exists()


def test_a_detail_without_a_stored_form_is_refused_at_once():
    with pytest.raises(TypeError, match="'gain_bound'"):
        Contraction(0.0, "lmi", np.eye(2), True, {"gain_bound": None})
    with pytest.raises(TypeError, match="'mixed'"):
        Contraction(0.0, "lmi", np.eye(2), True, {"mixed": [1.0, "a"]})
    c = Contraction(0.0, "lmi", np.eye(2), np.True_, {"n": np.int64(3), "xs": [1.0, 2.0], "names": ["a", "b"]})
    assert c.certified is True and type(c.details["n"]) is int and c.details["names"] == ("a", "b")
    np.testing.assert_array_equal(c.details["xs"], np.array([1.0, 2.0]))


def _write_like_before_the_fix(source, target) -> None:
    """A copy of an interval result as versions before ``certified_bound`` wrote it: the bound in ``certified``."""
    target.write_bytes(source.read_bytes())
    with h5py.File(target, "r+") as f:
        attrs = f["contraction"].attrs
        bound = float(attrs["certified_bound"])
        del attrs["certified_bound"]
        attrs["certified"] = bound


@pytest.fixture(scope="module")
def region_rate_unicycle(tmp_path_factory):
    """The paper's unicycle with the region's interval rate (``along_plan: 0``), as older versions solved it."""
    import yaml

    data = scenario_dict("unicycle.yaml")
    data["horizon"]["intervals"] = 100
    data["tube"]["rate"]["along_plan"] = 0
    result = run_solve(parse_scenario(yaml.safe_dump(data)))
    path = tmp_path_factory.mktemp("region") / "unicycle.h5"
    result.save(path, overwrite=False)
    return result, path


def test_older_files_with_the_bound_in_certified_read_as_certified(region_rate_unicycle, tmp_path):
    result, path = region_rate_unicycle
    assert result.contraction.rate == result.contraction.details["certified_bound"]  # older versions: the region's rate
    old = tmp_path / "old.h5"
    _write_like_before_the_fix(path, old)
    with h5py.File(old, "r") as f:
        assert isinstance(f["contraction"].attrs["certified"], np.float64)
    back = load_result(old)
    assert back.contraction.certified is True and back.guarantee == "certified"
    assert back.contraction.details["certified_bound"] == result.contraction.rate
    assert differences(result.contraction, back.contraction) == []  # the details' order aside, nothing is lost
    assert report.rate_detail_lines(back.contraction) == report.rate_detail_lines(result.contraction)


def test_a_number_in_certified_that_is_not_an_old_interval_bound_is_refused(solved_paper, tmp_path):
    for name, value in (("double_integrator_3d", 1.0), ("unicycle", 0.125)):  # an LMI file; a bound not the rate
        _, path = solved_paper[name]
        bad = tmp_path / f"{name}.h5"
        _write_like_before_the_fix(path, bad) if name == "unicycle" else bad.write_bytes(path.read_bytes())
        with h5py.File(bad, "r+") as f:
            f["contraction"].attrs["certified"] = value
        with pytest.raises(InputError, match="must be a boolean") as info:
            load_result(bad)
        assert info.value.field == "/contraction.certified" and str(bad) in str(info.value)


def test_a_validated_result_reads_back_with_its_validation(solved_paper, tmp_path):
    from erosion_cli.pipeline.validation import ValidationOptions, validate_file

    result, path = solved_paper["double_integrator_3d"]
    copy = tmp_path / "validated.h5"
    copy.write_bytes(path.read_bytes())
    found = validate_file(copy, ValidationOptions(paths=1000, workers=1, overwrite=True))
    back = load_result(copy)
    # The stored sample of paths is float32 by design (README, /validation/sample_paths): equal after that rounding.
    np.testing.assert_array_equal(back.validation.sample_paths, found.sample_paths.astype(np.float32))
    assert back.validation.sample_paths.dtype == found.sample_paths.dtype
    rounded = dataclasses.replace(found, sample_paths=back.validation.sample_paths)
    assert differences(dataclasses.replace(result, validation=rounded, path=copy), back) == []
