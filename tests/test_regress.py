"""Regression on trapezoid profiles (issue 5): the stored references pass, a 2 % change of a
physical parameter fails, the tube comparison itself, and the references' provenance."""
from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from fmu_gearbox.studies import harness, regress


@pytest.fixture(scope="module")
def fmu(ref_fmu):
    return ref_fmu  # conftest: the reference FMU, built once per session


def test_stored_references_pass(fmu):
    res = regress.regress(fmu=fmu)
    assert len(res) >= 5
    assert all(r.passed for r in res), regress.table(res)
    names = {r.name for r in res}
    # at least one default-causality and one speed/speed case
    assert {"trap20_ss_300k", "trap20_default_j20"} <= names


@pytest.mark.parametrize("case,param,value", [
    ("trap20_ss_300k", "material.youngs_modulus", 1.02 * 2.06e11),  # all mesh stiffnesses
    ("trap20_ss_300k", "carrier.k_shaft", 1.02 * 5.0e8),             # main-shaft stiffness
    ("trap20_default_j20", "support.sun.kx", 1.02 * 1e10),           # a bearing stiffness
])
def test_two_percent_change_of_a_physical_parameter_fails(fmu, case, param, value):
    (r,) = regress.regress(cases=[case], overrides={param: value}, fmu=fmu)
    assert not r.passed, regress.table([r])
    assert r.worst_ratio > 3.0  # clearly outside, not at the edge of the tube


def test_compare_tube():
    t = np.arange(0, 0.1, 1e-3)
    ref = pd.DataFrame({"a": 1e5 + 1e3 * np.sin(60 * t), "b": np.zeros_like(t)},
                       index=pd.Index(t, name="time"))
    units = {"a": "N", "b": "N"}
    assert regress.compare(ref, ref.iloc[::4], units).passed
    inside = ref.assign(a=ref["a"] * (1 + 0.5e-3))  # 50 N < 1e-3 * 1.01e5 + 1 N
    assert regress.compare(inside, ref.iloc[::4], units).passed
    out = ref.assign(a=ref["a"] * (1 + 2e-3))
    r = regress.compare(out, ref.iloc[::4], units)
    assert not r.passed and r.worst_signal == "a" and r.n_outside > 0
    # a signal that is zero in the reference is held to atol
    assert not regress.compare(ref.assign(b=2.0), ref, units).passed
    assert regress.compare(ref.assign(b=0.5), ref, units).passed
    # a shorter run or a missing signal fails
    assert not regress.compare(ref.iloc[:50], ref, units).passed
    assert not regress.compare(ref[["a"]], ref, units).passed


def test_references_are_small_documented_and_cross_checked():
    readme = regress.REG_DIR / "README.md"
    assert readme.exists() and "--update" in readme.read_text()
    for f in regress.case_files():
        csv = regress.REF_DIR / f"{f.stem}.csv"
        meta = json.loads((regress.REF_DIR / f"{f.stem}.json").read_text())
        assert csv.stat().st_size < 50_000
        assert meta["cross_check"]["direct_ok"] and meta["cross_check"]["balances_ok"]
        assert meta["cross_check"]["direct_solver_max_rel_diff"] < 1e-9
        assert set(pd.read_csv(csv, index_col="time").columns) == set(meta["units"]) - {"time"}


def test_fmu_run_equals_direct_solver(fmu):
    """The FMU path (fmpy input table fed one step ahead, linear input hold) gives the same
    numbers as fmu_gearbox.sim.solver driven directly with the profile samples."""
    scn = harness.load_scenario(regress.CASES_DIR / "trap15_default_j200_600k.toml")
    r = harness.run(scn, fmu, progress=False)
    d = regress.direct_solver_run(scn)
    cols = regress.signals(scn.n_planets)
    assert np.abs(r.df[cols].to_numpy() - d[cols].to_numpy()).max() == 0.0
