"""Schema errors: every problem at once, at its field and position, with did-you-means."""

import copy

import pytest
import yaml

from erosion_cli.errors import InputError, InputErrors
from erosion_cli.scenario.schema import parse_scenario

from .conftest import scenario_dict

BASE = scenario_dict("double_integrator_3d.yaml")


def problems(edit) -> list[InputError]:
    data = copy.deepcopy(BASE)
    edit(data)
    with pytest.raises(InputError) as info:
        parse_scenario(yaml.safe_dump(data, sort_keys=False), "s.yaml")
    return list(info.value.problems) if isinstance(info.value, InputErrors) else [info.value]


def test_a_value_no_member_of_a_plain_union_takes_is_one_problem_at_the_member_that_got_furthest():
    # noise.g is a number, a list or a matrix: [[1, 'x']] is a matrix with a bad entry.
    found = problems(lambda d: d["noise"].update(g=[[1.0, "x"]]))
    assert [(p.field, p.message.split(";")[0]) for p in found] == [
        ("noise.g[0][1]", "Input should be a valid number, unable to parse string as a number")]
    found = problems(lambda d: d["tube"].update(epsilon="often"))
    assert [p.field for p in found] == ["tube.epsilon"]


def test_a_misspelt_key_is_not_also_a_missing_field():
    found = problems(lambda d: d["horizon"].update(intervalls=d["horizon"].pop("intervals")))
    assert [(p.field, p.message) for p in found] == [
        ("horizon.intervalls", "unknown key 'intervalls' (did you mean 'intervals'?)")]
    # A key far from every field is unknown, and the field it does not replace is still missing.
    found = problems(lambda d: d["horizon"].update(steps=d["horizon"].pop("intervals")))
    assert sorted(p.field for p in found) == ["horizon.intervals", "horizon.steps"]


def test_every_problem_has_its_position_and_they_come_in_file_order():
    def edit(d):
        d["tube"]["delta"] = 2.0
        d["start"][0] = "zero"
        d["obstacles"][3]["lower"] = [1.0]
        d["obstacles"][2]["shape"] = "bx"
    found = problems(edit)
    assert [p.field for p in found] == ["start[0]", "obstacles[2].shape", "tube.delta"]
    assert all(p.line is not None and p.column is not None for p in found)
    assert [p.line for p in found] == sorted(p.line for p in found)
    assert "did you mean 'box'?" in found[1].message


def test_a_missing_discriminator_is_named():
    found = problems(lambda d: d["obstacles"][0].pop("shape"))
    assert [(p.field, p.message) for p in found] == [
        ("obstacles[0].shape", "required field is missing (it selects the kind of entry)")]


def test_the_report_lists_at_most_twenty_problems():
    def edit(d):
        d["obstacles"] = [{**d["obstacles"][0], "name": f"o{i}", "radius": -1.0} for i in range(23)]
    found = problems(edit)
    assert len(found) == 23
    error = InputErrors(found)
    assert len(error.messages()) == 21 and error.messages()[-1] == "s.yaml: ... and 3 more problems"
    assert str(error).count("\n") == 20


def test_a_field_of_another_kind_is_named_as_such_not_suggested_as_itself():
    # method: lmi with the sampled method's fields left in (issue 25: "did you mean 'samples'?").
    found = problems(lambda d: d["tube"].__setitem__("rate", {"method": "lmi", "samples": 2000, "seed": 0}))
    assert [(p.field, p.message) for p in found] == [
        (f"tube.rate.{key}", f"unknown key {key!r}: method 'lmi' has no such field (it is one elsewhere in the "
                             "schema); remove it") for key in ("samples", "seed")]
    # A field of another section, in a section without kinds.
    found = problems(lambda d: d["horizon"].update(radius=1.0))
    assert [(p.field, p.message) for p in found] == [
        ("horizon.radius", "unknown key 'radius': this section has no such field (it is one elsewhere in the "
                           "schema); remove it")]
    assert all("did you mean" not in p.message for p in found)
