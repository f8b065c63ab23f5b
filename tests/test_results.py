"""The HDF5 result file: documented layout, round trip, atomic writes, refusal of foreign files."""

import os
import stat

import h5py
import numpy as np
import pytest

from erosion_cli.errors import InputError, OutputExists
from erosion_cli.io.results import FORMAT, FORMAT_VERSION, atomic_path, load_result

from .same import differences


def test_layout_has_the_documented_names(solved_paper):
    _, path = solved_paper["double_integrator_3d"]
    with h5py.File(path, "r") as f:
        assert f.attrs["format"] == FORMAT and f.attrs["format_version"] == FORMAT_VERSION
        assert f.attrs["status"] == "solved"
        for key in ("erosion_version", "created"):
            assert key in f.attrs
        assert "double_integrator" in f["scenario"][()].decode()
        N = f["nominal/u"].shape[0]
        assert f["nominal/t"].shape == (N + 1,) and f["nominal/x"].shape == (N + 1, 6)
        assert f["nominal/x_ref"].shape == (N, 6) and f["nominal/u"].shape == (N, 3)
        assert f["closed_loop/noise"].shape == (6, 6) and f["closed_loop/K"].shape == (3, 6)
        assert f["closed_loop"].attrs["model"] == "double_integrator"
        assert f["contraction"].attrs["method"] == "lmi" and f["contraction/metric"].shape == (6, 6)
        assert f["tube/radius"].shape == (N + 1,) and f["tube/erosion"].shape == (N + 1,)
        for key in ("sigma", "delta", "epsilon", "window", "n"):
            assert key in f["tube"].attrs
        assert f["obstacles/centre"].attrs["shape"] == "sphere"
        assert list(f["obstacles/centre"].attrs["axes"]) == [0, 1, 2]
        assert f["obstacles/slab"].attrs["shape"] == "box"
        for key in ("return_status", "success", "iterations", "solve_time_s", "objective"):
            assert key in f["solver"].attrs


def test_round_trip_preserves_the_result(solved_paper, stored_paper):
    for name, (result, _) in solved_paper.items():
        res = stored_paper[name]
        # Every field (tests/test_contraction_file.py covers every contraction method), the sets in their order;
        # the closed loop rebuilt from the file alone has the same drift and law.
        assert differences(result, res) == []
        assert [o.name for o in res.obstacles] == [o.name for o in result.obstacles] and res.path is not None
        rng = np.random.default_rng(0)
        x, u, r = rng.normal(size=(res.loop.n, 5)), rng.normal(size=(res.loop.p, 5)), rng.normal(size=(res.loop.n, 5))
        np.testing.assert_allclose(res.cost.running(x, u, r, 0.7), result.cost.running(x, u, r, 0.7), rtol=1e-14)


def test_existing_file_is_not_overwritten(solved_paper, tmp_path):
    result, _ = solved_paper["unicycle"]
    target = tmp_path / "r.h5"
    target.write_bytes(b"precious")
    with pytest.raises(OutputExists):
        result.save(target, overwrite=False)
    assert target.read_bytes() == b"precious"
    result.save(target, overwrite=True)
    assert load_result(target).status == "solved"


def test_interrupted_write_leaves_the_file_as_it_was(tmp_path):
    target = tmp_path / "r.h5"
    target.write_bytes(b"before")
    with pytest.raises(KeyboardInterrupt):
        with atomic_path(target, overwrite=True) as tmp:
            tmp.write_bytes(b"half")
            raise KeyboardInterrupt
    assert target.read_bytes() == b"before"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.h5"]


@pytest.fixture
def restore_umask():
    """Restore the process umask after a test that sets it."""
    before = os.umask(0o022)
    os.umask(before)
    yield
    os.umask(before)


def mode(path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


@pytest.mark.usefixtures("restore_umask")
@pytest.mark.parametrize("mask,expected", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_a_result_file_gets_the_permissions_of_the_umask(solved_paper, tmp_path, mask, expected):
    result, _ = solved_paper["unicycle"]
    os.umask(mask)
    result.save(tmp_path / "r.h5", overwrite=False)
    assert mode(tmp_path / "r.h5") == expected


@pytest.mark.usefixtures("restore_umask")
def test_a_replaced_or_extended_file_keeps_its_permissions(solved_paper, tmp_path):
    result, _ = solved_paper["unicycle"]
    os.umask(0o022)
    target = tmp_path / "r.h5"
    result.save(target, overwrite=False)
    os.chmod(target, 0o640)
    result.save(target, overwrite=True)
    assert mode(target) == 0o640
    with atomic_path(target, overwrite=False, copy_existing=True) as tmp:
        with h5py.File(tmp, "r+") as f:
            f.attrs["extra"] = 1
    assert mode(target) == 0o640 and load_result(target).status == "solved"


@pytest.mark.parametrize("content,fragment", [
    (None, "no such file"),
    (b"not hdf5 at all", "not a readable HDF5 file"),
])
def test_foreign_files_are_refused(tmp_path, content, fragment):
    path = tmp_path / "x.h5"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(InputError, match=fragment):
        load_result(path)


def test_other_formats_and_versions_are_refused(tmp_path, solved_paper):
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f.attrs["format"] = "something-else"
    with pytest.raises(InputError, match="not an erosion result"):
        load_result(other)
    _, path = solved_paper["unicycle"]
    newer = tmp_path / "newer.h5"
    newer.write_bytes(path.read_bytes())
    with h5py.File(newer, "r+") as f:
        f.attrs["format_version"] = 99
    with pytest.raises(InputError, match="layout version 99"):
        load_result(newer)
    truncated = tmp_path / "truncated.h5"
    truncated.write_bytes(path.read_bytes())
    with h5py.File(truncated, "r+") as f:
        del f["tube"]
    with pytest.raises(InputError, match="incomplete"):
        load_result(truncated)
