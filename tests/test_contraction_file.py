"""``/contraction`` in the result file: a boolean ``certified`` for every method, details that read back as they
were written, refused collisions and old files; and the whole ``Result`` through ``save`` and ``load_result``."""

from __future__ import annotations

import dataclasses

import h5py
import numpy as np
import pytest

from erosion_cli.report import wording as report
from erosion_cli.tube.contraction import Contraction
from erosion_cli.tube.details import (AlongPlanDetails, BoxSearchDetails, CertifiedDetails, DeclaredDetails,
                                      LawGainDetails, LmiDetails, RegionDetails, SampledDetails, SynthesisDetails,
                                      WorstPoint)
from erosion_cli.errors import InputError
from erosion_cli.io.hdf5_read import load_result
from erosion_cli.io.hdf5_write import CONTRACTION_FIELDS, detail_attrs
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
    # Every record of its class, every detail with its exact type (the comparison above counts numpy scalars as
    # Python ones), in the order written.
    assert [type(r) for r in back.contraction.records] == [type(r) for r in result.contraction.records]
    solved, stored = detail_attrs(result.contraction), detail_attrs(back.contraction)
    assert list(stored) == list(solved)
    assert {k: type(v) for k, v in stored.items()} == {k: type(v) for k, v in solved.items()}
    assert report.rate_detail_lines(back.contraction) == report.rate_detail_lines(result.contraction)
    assert report.solve_summary(back)[:4] == report.solve_summary(result)[:4]


def _content(path) -> list[tuple]:
    """Every group, dataset and attribute of a result file, in the file's order, with exact values and types.

    Left out: what depends on when and how the file was written (``created``, the command line and the
    versions), and the dimension-scale references (object references, equal only within one file).
    """
    out: list[tuple] = []

    def attrs(name: str, obj) -> None:
        for key, value in obj.attrs.items():
            if key in ("created", "command_line", "DIMENSION_LIST", "REFERENCE_LIST") or key.endswith("_version"):
                continue
            array = np.asarray(value)
            out.append((name, key, type(value).__name__, array.dtype.str, array.shape, array.tobytes()
                        if array.dtype.kind != "O" else repr(array.tolist())))

    def visit(name: str, obj) -> None:
        if isinstance(obj, h5py.Dataset):
            data = np.asarray(obj[()])
            out.append((name, obj.dtype.str, obj.shape, obj.compression,
                        data.tobytes() if data.dtype.kind != "O" else repr(data.tolist())))
        attrs(name, obj)

    with h5py.File(path, "r") as f:
        attrs("/", f)
        f.visititems(visit)
    return out


@pytest.mark.parametrize("label", ["lmi", "interval", "synthesized"])
def test_a_result_read_back_is_the_solved_one_and_saves_the_same_file(solved_methods, tmp_path, label):
    """Save, load, compare the whole objects; save what was loaded, compare the two files entry by entry.

    A linear loop (LMI), a certified nonlinear one (interval branch and bound, rate along the plan) and a
    synthesized gain: every field of the result, the closed loop's parameters and the contraction's details
    with their types, every array exactly (no tolerance), and the file written from the loaded result is the
    first file again, attribute order included.
    """
    solved, path = solved_methods[label]
    back = load_result(path)
    assert back.path == path
    assert differences(dataclasses.replace(solved, path=path), back) == []
    again = tmp_path / "again.h5"
    assert back.save(again).path == again
    assert _content(again) == _content(path)
    assert differences(back, load_result(again)) == []


def test_the_comparison_sees_a_changed_detail_type_and_a_changed_array(solved_methods):
    result, path = solved_methods["interval"]
    c = result.contraction
    boxes = c.details.boxes
    changed = dataclasses.replace(c, details=dataclasses.replace(c.details, boxes=float(boxes)))
    assert differences(c, changed) == [f"result.details.boxes: int {boxes!r} against float {float(boxes)!r}"]
    metric = c.metric.copy()
    metric[0, 0] = np.nextafter(metric[0, 0], 2.0)
    assert differences(c, dataclasses.replace(c, metric=metric)) == ["result.metric: values differ (largest "
                                                                     f"difference {metric[0, 0] - c.metric[0, 0]:.3g})"]


@pytest.mark.parametrize("method", [LmiDetails, SynthesisDetails, SampledDetails, CertifiedDetails, DeclaredDetails])
def test_no_two_records_of_one_contraction_write_the_same_attribute(method):
    """A method's record and the later stages' never share a name, nor use one of the group's own fields."""
    names = [name for record in (method, BoxSearchDetails, LawGainDetails, AlongPlanDetails) for name in record.names()]
    assert len(names) == len(set(names))
    assert not set(names) & set(CONTRACTION_FIELDS)


def test_a_record_reads_back_from_the_attributes_it_writes():
    region = RegionDetails([0.0, -1.0], [1.0, 1.0], [-2.0], [2.0])
    record = SampledDetails(samples=np.int64(3), seed=0, sampled_raw=np.float64(0.5), sampled_refined=0.75,
                            region=region, worst=WorstPoint([0.5, 0.0], [1.0], [0.5, 0.1]))
    assert type(record.samples) is int and type(record.sampled_raw) is float
    assert [name for name, _ in record.items()] == [
        "samples", "seed", "sampled_raw", "sampled_refined", "region_state_lower", "region_state_upper",
        "region_input_lower", "region_input_upper", "worst_state", "worst_input", "worst_reference"]
    assert differences(SampledDetails.from_items(dict(record.items())), record) == []
    assert LawGainDetails.from_items(dict(record.items())) is None


def test_a_detail_without_a_stored_form_is_refused_at_once():
    with pytest.raises(TypeError, match="'note'"):
        DeclaredDetails(note={"a": 1})
    with pytest.raises(TypeError, match="'synthesis_blocks'"):
        SynthesisDetails(synthesis_blocks=[1.0, "a"])
    d = LmiDetails(objective="rate", structure="one coupled block", fastest_rate=np.float32(-1.0))
    c = Contraction(0.0, "lmi", np.eye(2), np.True_, d)
    assert c.certified is True and type(c.details.fastest_rate) is float and type(c.details.structure) is str
    plan = AlongPlanDetails(plan_rates_solved=[1.0, 2.0], plan_note="plan 1 accepted")
    np.testing.assert_array_equal(plan.plan_rates_solved, np.array([1.0, 2.0]))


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
    assert result.contraction.rate == result.contraction.details.certified_bound  # older versions: the region's rate
    old = tmp_path / "old.h5"
    _write_like_before_the_fix(path, old)
    with h5py.File(old, "r") as f:
        assert isinstance(f["contraction"].attrs["certified"], np.float64)
    back = load_result(old)
    assert back.contraction.certified is True and back.guarantee == "certified"
    assert back.contraction.details.certified_bound == result.contraction.rate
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
