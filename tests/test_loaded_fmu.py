"""The FMU loaded once per process (fmu_gearbox.studies.loaded_fmu), as harness.simulate runs
every case of a sweep: model description and extraction once, one instance reused through
fmi2Reset. Its results must be those of a fresh FMU instance, case after case.

The reference for each case is an independent fresh run: ``fmpy.simulate_fmu`` on the .fmu
file (new extraction, new instance, freed at the end), with the same start values and input
table, as the harness ran every case before the reuse. Every output column and the time
column must be equal bit for bit. The cases differ in a parameter that changes the result
(asserted), and the default case runs after the modified one, so a parameter that survived the
reset would show. A case that fails (initialization refused; a master-side exception after
initialization, which leaves the instance initialized and not terminated) must not change the
next case either, and the reused instance must still deliver the FMU's log messages.

The FMU's model for changed parameters comes from ``fmu.adapter.model_for`` (built once per
process and parameter set, later calls get an unpickled copy): the references are run first
on an emptied cache, so they build the model and the harness runs use the copies.
"""
from __future__ import annotations

import os
import shutil

import numpy as np
import pytest
from fmpy import simulate_fmu

from fmu_gearbox.fmu import adapter
from fmu_gearbox.studies import harness, loaded_fmu
from fmu_gearbox.studies.scenario import load_scenario

SCN = harness.REPO / "scenarios" / "constant_20rpm.toml"
STIFFER = {"damping.ratio": 0.02}  # the model is rebuilt: the fitted element damping changes


@pytest.fixture(scope="module")
def fmu(ref_fmu):
    return ref_fmu


@pytest.fixture(scope="module")
def scn():
    return load_scenario(SCN, ci=True)


def fresh(fmu, scn, extra=None) -> np.ndarray:
    """The case on a fresh instance: fmpy.simulate_fmu on the .fmu file."""
    sv = scn.start_values()
    sv.update(extra or {})
    t = scn.times()
    try:
        return simulate_fmu(str(fmu), start_time=0.0, stop_time=scn.duration,
                            output_interval=scn.step, start_values=sv,
                            input=harness.input_table(t, scn.input_values(t)),
                            debug_logging=True, logger=lambda *a: None)
    finally:
        harness.restore_fmpy_logger()


def assert_identical(r: harness.RunResult, ref: np.ndarray) -> None:
    assert r.completed, (r.t_end, r.messages, r.error)
    assert np.array_equal(r.df.index.to_numpy(), ref["time"])
    differ = [c for c in r.df.columns if not np.array_equal(r.df[c].to_numpy(), ref[c])]
    assert not differ, differ[:5]


def test_reused_instance_gives_fresh_results_case_after_case(fmu, scn):
    adapter._MODELS.clear()
    ref_default, ref_stiffer = fresh(fmu, scn), fresh(fmu, scn, STIFFER)
    # the parameter matters, so a leaked value would show
    assert not np.array_equal(ref_default["sun.tau"], ref_stiffer["sun.tau"])
    first = harness.simulate(scn, fmu, progress=False, extra_start_values=STIFFER)
    lf = loaded_fmu.load(fmu)
    assert len(lf.idle) == 1
    inst = lf.idle[0]
    second = harness.simulate(scn, fmu, progress=False)
    assert lf.idle == [inst]  # the same instance ran the second case (reset, not new)
    third = harness.simulate(scn, fmu, progress=False, extra_start_values=STIFFER)
    assert lf.idle == [inst]
    assert_identical(first, ref_stiffer)
    assert_identical(second, ref_default)
    assert_identical(third, ref_stiffer)


def test_a_failed_case_does_not_poison_the_next(fmu, scn):
    ref = fresh(fmu, scn)
    harness.simulate(scn, fmu, progress=False)  # an idle instance to reuse
    # refused at initialization (FMU side): the reused instance reports why
    bad = harness.simulate(scn, fmu, progress=False,
                           extra_start_values={"material.youngs_modulus": -2.06e11})
    assert not bad.completed
    assert any("initialization failed" in m and "youngs_modulus" in m for m in bad.messages), \
        bad.messages
    assert_identical(harness.simulate(scn, fmu, progress=False), ref)
    # a master-side failure after initialization (fmpy raises for a start value it cannot
    # set): the instance is left initialized, not terminated
    odd = harness.simulate(scn, fmu, progress=False, extra_start_values={"no.such": 1.0})
    assert not odd.completed and "no.such" in (odd.error or ""), odd.error
    assert_identical(harness.simulate(scn, fmu, progress=False), ref)


def test_a_rebuilt_fmu_file_is_loaded_again(tmp_path, fmu, scn):
    """ensure_fmu replaces the file (os.replace): the next run must use the new file."""
    path = tmp_path / "gb.fmu"
    shutil.copy(fmu, path)
    r1 = harness.simulate(scn, path, progress=False)
    old = loaded_fmu.load(path)
    tmp = tmp_path / "gb.tmp"
    shutil.copy(fmu, tmp)
    os.replace(tmp, path)
    new = loaded_fmu.load(path)
    assert new is not old and new.unzipdir != old.unzipdir and old.idle == []
    r2 = harness.simulate(scn, path, progress=False)
    assert r1.completed and r2.completed
    assert all(np.array_equal(r1.df[c], r2.df[c]) for c in r1.df.columns)


def test_model_for_gives_unshared_copies_of_the_build():
    """A copy equal to a new build, array for array, that the caller may change freely."""
    from fmu_gearbox.analysis.damping import build_model
    from fmu_gearbox.config import parse_config
    from fmu_gearbox.studies.scenario import fmu_adapter_for

    ad = fmu_adapter_for(harness.DEFAULT_CONFIG)
    ad.set_value("damping.ratio", 0.013)
    raw = ad.config_raw()
    adapter._MODELS.clear()
    a = adapter.model_for(raw, "a.toml")
    b = adapter.model_for(raw, "b.toml")
    assert b.config.source == "b.toml" and a.config.source == "a.toml"
    ref = build_model(parse_config(raw, "b.toml"))
    assert b.config == ref.config
    for name in ("M", "K", "C"):
        assert np.array_equal(getattr(b, name), getattr(ref, name)), name
    b.K[0, 0] += 1.0  # a caller changing its copy leaves the next copy alone
    assert np.array_equal(adapter.model_for(raw, "c.toml").K, ref.K)


def test_the_extracted_fmu_is_not_left_on_sys_path(fmu, scn):
    """Instantiation puts the FMU's resources first on sys.path; the folder lives on now, and
    processes spawned later (Dask LocalCluster workers inherit sys.path) imported the bundled
    fmu_gearbox from it, which has no studies: their sweep cases failed."""
    import sys

    harness.simulate(scn, fmu, progress=False)
    lf = loaded_fmu.load(fmu)
    assert not [p for p in sys.path if str(p).startswith(lf.unzipdir)]
