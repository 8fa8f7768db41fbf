"""Properties of sweeps: what makes a cell the same cell, resume and rebuild after edits,
the sweep's seed, and a writer that fails after any of its writes.

* A store resumed or rebuilt after a random edit of its spec (values added, removed --
  refused without --force, the store unchanged --
  reordered or inserted before existing ones; a scale written as absolute values) equals
  a fresh run of the edited spec, cell by cell, keys included.
* The sweep's seed changes the perturbed starts and the noise seeds, and nothing else.
* Fault injection instead of timing: the store's writer is made to fail after each of its
  writes in turn; whatever was written, every cell reads back either absent (key 0) or
  complete and equal to the uninterrupted run, and a resume completes the store.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mjfuzzy.studies.sweep import resolve, run_sweep
from mjfuzzy.studies.sweep import store as store_mod
from mjfuzzy.studies.sweep.cell import EPISODE_VARS, build_cell
from mjfuzzy.studies.sweep.report import open_sweep
from mjfuzzy.studies.sweep.run import axes_meta
from mjfuzzy.studies.sweep.spec import cell_key

#: Three sweeps per example: a third of the profile's count.
FEW = settings(max_examples=max(6, settings.default.max_examples // 3))

BASE = {"scenario": "pendulum", "plant": "analytic", "steps": 40, "seeds": 2,
        "x0_spread": 0.05}
M_VALUES = [1.0, 2.0, 3.0, 4.0]
DELAYS = [0, 1, 2]


def _run(spec, out):
    return run_sweep(spec, out, progress=False, report=False)


def _cells(ds) -> dict:
    """``{cell key: {variable: values}}`` of the stored cells."""
    dims = ds["status"].dims[:-1]
    out = {}
    for index in np.ndindex(ds["cell_key"].shape):
        key = int(ds["cell_key"].values[index])
        if key:
            out[key] = {v: ds[v].values[index] for v in EPISODE_VARS}
            out[key]["coords"] = tuple(ds[d].values[i].item() for d, i in zip(dims, index,
                                                                               strict=True))
    return out


def _same_cells(a: dict, b: dict):
    assert sorted(a) == sorted(b)
    for key in a:
        assert a[key]["coords"] == b[key]["coords"], key
        for v in EPISODE_VARS:
            np.testing.assert_array_equal(a[key][v], b[key][v], err_msg=v)


@st.composite
def edits(draw):
    """A first spec and an edited one: m values and delays drawn from fixed pools (so
    edits share cells), reordered, the m axis possibly as a scale of the scenario's 2 kg."""
    def pick(pool):
        values = draw(st.lists(st.sampled_from(pool), min_size=1, max_size=3, unique=True))
        return values
    first = {"m": pick(M_VALUES), "delay": pick(DELAYS)}
    second = {"m": pick(M_VALUES), "delay": pick(DELAYS)}
    scale = draw(st.booleans())
    return first, second, scale


def _spec(axes, scale=False):
    m = {"scale": [v / 2.0 for v in axes["m"]]} if scale else list(axes["m"])
    return {**BASE, "axes": {"m": m, "delay": list(axes["delay"])}}


@pytest.mark.slow
@FEW
@given(edits())
def test_a_rebuilt_store_equals_a_fresh_run_of_the_edited_spec(tmp_path_factory, case):
    # catches: a key that depends on a value's position, a rebuild that keeps a cell
    # under another value, or a scale axis taken for the absolute one (a scale also
    # multiplies the scheduled value: another sweep, refused)
    # Since 0.7.1 an edit that no longer reaches a stored cell (a value removed) is
    # refused naming --force, the store unchanged; with --force it is rebuilt. Which
    # edits remove one is re-derived from the resolved grids (nominal values added).
    from mjfuzzy.errors import ConfigError

    first, second, scale = case
    root = tmp_path_factory.mktemp("edit")
    stored = _cells(_run(_spec(first), root / "a"))
    grids = [{a.name: set(a.values) for a in resolve(_spec(x)).axes} for x in (first, second)]
    removes = any(grids[0][name] - grids[1][name] for name in grids[0])
    if removes:
        with pytest.raises(ConfigError, match="--force"):
            _run(_spec(second), root / "a")
        _same_cells(_cells(open_sweep(root / "a")), stored)
        resumed = run_sweep(_spec(second), root / "a", progress=False, report=False,
                            force=True)
    else:
        resumed = _run(_spec(second), root / "a")
    fresh = _run(_spec(second), root / "b")
    _same_cells(_cells(resumed), _cells(fresh))
    if scale:  # the same numbers as scales: another axis kind, so another sweep
        from mjfuzzy.errors import ConfigError

        with pytest.raises(ConfigError, match="holds another sweep"):
            _run(_spec(second, scale=True), root / "a")


def test_inserting_a_value_before_the_others_keeps_every_stored_cell(tmp_path):
    # catches: cells stored by position (index) instead of by key
    _run(_spec({"m": [2.0, 3.0], "delay": [0, 1]}), tmp_path / "a")
    before = _cells(_run(_spec({"m": [2.0, 3.0], "delay": [0, 1]}), tmp_path / "a"))
    after = _cells(_run(_spec({"m": [1.0, 2.0, 3.0], "delay": [2, 0, 1]}), tmp_path / "a"))
    for key, cell in before.items():
        assert key in after
        for v in EPISODE_VARS:
            np.testing.assert_array_equal(after[key][v], cell[v])


@given(st.integers(0, 2**31 - 1), st.integers(0, 2**31 - 1))
def test_the_sweeps_seed_changes_the_starts_and_only_the_starts(s1, s2):
    # catches: the seed not reaching the perturbed starts, or changing anything else
    def episodes(seed):
        spec = resolve({**BASE, "seed": seed, "axes": {"m": [2.0], "noise": [1e-3]}})
        return build_cell(spec.base, axes_meta(spec), {"m": 2.0, "noise": 1e-3})[0]
    a, b = episodes(s1), episodes(s2)
    x0a = [e.x0 for e in a]
    x0b = [e.x0 for e in b]
    if s1 != s2:
        assert x0a != x0b
    else:
        assert x0a == x0b
    assert [e.seed for e in a] == [s1 + i for i in range(len(a))]
    assert [e.seed for e in b] == [s2 + i for i in range(len(b))]
    for ea, eb in zip(a, b, strict=True):
        same = ea.replace(x0=eb.x0, seed=eb.seed, choices=eb.choices)
        for f in ("params", "schedule", "delta", "noise_std", "delay", "u_max", "controller",
                  "estimates"):
            assert getattr(same, f) == getattr(eb, f), f
        np.testing.assert_array_equal(same.A0, eb.A0)


def test_the_cell_key_depends_on_the_values_not_their_order():
    base = resolve(_spec({"m": [1.0, 2.0], "delay": [0]})).base
    assert cell_key(base, {"m": 1.0, "delay": 0}) == cell_key(base, {"delay": 0, "m": 1.0})
    assert cell_key(base, {"m": 1.0, "delay": 0}) != cell_key(base, {"m": 2.0, "delay": 0})
    other = dict(base, seed=base["seed"] + 1)
    assert cell_key(other, {"m": 1.0, "delay": 0}) != cell_key(base, {"m": 1.0, "delay": 0})


class _Fail(Exception):
    pass


def _writes(spec, tmp_path) -> int:
    """How many files the store's writer writes for the whole sweep."""
    count = [0]
    real = store_mod._put

    def counting(path, data):
        count[0] += 1
        real(path, data)
    store_mod._put = counting
    try:
        _run(spec, tmp_path / "count")
    finally:
        store_mod._put = real
    return count[0]


@pytest.mark.slow
def test_a_writer_failing_after_any_write_leaves_cells_absent_or_whole(tmp_path,
                                                                        monkeypatch):
    # catches: the cell key written before the cell's variables (a kill between them
    # leaves a cell that reads as done but holds fill values), or a partial chunk file
    spec = _spec({"m": [1.0, 2.0], "delay": [0, 1]})
    reference = _cells(_run(spec, tmp_path / "ref"))
    n = _writes(spec, tmp_path)
    assert n == len(reference) * (len(EPISODE_VARS) + 1)
    real = store_mod._put
    for fail_after in range(1, n + 1):
        out = tmp_path / f"f{fail_after}"
        count = [0]

        def failing(path, data, count=count, fail_after=fail_after):
            real(path, data)
            count[0] += 1
            if count[0] == fail_after:
                raise _Fail(f"after write {fail_after}: {path.name}")
        monkeypatch.setattr(store_mod, "_put", failing)
        if fail_after < n:
            with pytest.raises(_Fail):
                _run(spec, out)
        else:  # the last write completes the store; the failure comes after it
            with pytest.raises(_Fail):
                _run(spec, out)
        monkeypatch.setattr(store_mod, "_put", real)
        from mjfuzzy.studies.sweep.store import SweepStore

        partial = _cells(SweepStore(out / "results.zarr", resolve(spec)).dataset())
        assert len(partial) == fail_after // (len(EPISODE_VARS) + 1)
        for key, cell in partial.items():  # present means whole and right
            for v in EPISODE_VARS:
                np.testing.assert_array_equal(cell[v], reference[key][v], err_msg=v)
        assert not list(out.rglob("*.partial"))
        _same_cells(_cells(_run(spec, out)), reference)  # and a resume completes it


def test_the_status_variable_declares_all_four_codes(tmp_path):
    # CF flag attributes: a reader that labels codes by flag_values must know 3 (limit)
    # (catches: flag_values = [0, 1, 2], which left limit cells unlabelled)
    import zarr

    from mjfuzzy.studies.sweep.cell import STATUS_CODES

    _run(_spec({"m": [2.0], "delay": [0]}), tmp_path / "s")
    attrs = zarr.open_array(str(tmp_path / "s" / "results.zarr" / "status"), mode="r").attrs
    assert list(attrs["flag_values"]) == sorted(STATUS_CODES.values())
    names = {"bounded": "not_settled"}
    assert attrs["flag_meanings"].split() == [names.get(k, k) for k in sorted(
        STATUS_CODES, key=STATUS_CODES.get)]
