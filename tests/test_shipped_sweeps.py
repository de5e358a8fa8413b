"""Every shipped sweep (sweeps/*.toml) end to end, as a user runs it (issue 18 item 8): the
``sweep`` command with ``--ci`` (the sweep's reduced [ci] variant), then the files it writes.

The table has one row per listed case with the listed parameter values (read here from the
TOML, not from the sweep code), no case failed, every numeric figure is finite; every plot
the command reports and the ``<name>.png`` docs/sweeps.md promises is a real PNG with content.
Plus independent facts per study, so a plot of wrong numbers does not pass: sorted natural
frequencies neither fall nor rise faster than sqrt(k) when bearings stiffen (min-max
theorem), equal bearings share the load equally and the planets together carry the static
torque, and the mesh frequency is z_r w_c / 2 pi of the listed speed.

The modal sweep (the one whose plot crashed with NameError) runs in a subprocess of
``python -m fmu_gearbox sweep`` with the default two-worker LocalCluster; the two FMU sweeps
run in-process through ``fmu_gearbox.cli.main`` with ``--workers 0`` (the FMU and the compiled
kernel are already loaded there). About 25 s together on 2 cores.
"""
from __future__ import annotations

import math
import os
import subprocess
import sys
import tomllib
from itertools import product
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parent.parent
SWEEPS = sorted((ROOT / "sweeps").glob("*.toml"))
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
IN_SUBPROCESS = {"frequencies_vs_bearing_stiffness"}
# what each plot kind writes besides <name>.png (docs/sweeps.md, "What it writes")
PLOT_FILES = {"modal_vs_stiffness": ["dimensionless_slope.csv", "tracked_frequencies.csv"],
              "speed_response": ["modes.csv"], "load_sharing": [], "lines": [], "curves": [],
              "histogram": ["statistics.csv"], "spectrum": ["sidebands.csv"]}


def _listed(d: dict) -> np.ndarray:
    """The values a [[parameter]] (or its [ci.parameter.<column>] override) lists."""
    if "values" in d:
        return np.asarray(d["values"], float)
    if "linspace" in d:
        return np.linspace(*d["linspace"][:2], d["linspace"][2])
    return np.logspace(*d["logspace"][:2], d["logspace"][2])


def expected_cases(raw: dict) -> pd.DataFrame:
    """Listed parameter values of the CI variant, one row per case (grid: first parameter
    slowest, as docs/sweeps.md states)."""
    over = raw["ci"].get("parameter", {})
    cols, vals = [], []
    for d in raw["parameter"]:
        col = d.get("column", (d.get("targets") or [d.get("target")])[0])
        cols.append(col)
        vals.append(_listed(over.get(col, d)))
    assert "case" not in raw
    if raw["sweep"].get("mode", "grid") == "list":  # zipped columns
        return pd.DataFrame(dict(zip(cols, vals)))
    return pd.DataFrame(list(product(*vals)), columns=cols)


def run_cli(path: Path, out: Path, capsys) -> str:
    """Run the sweep command as a user does; returns its standard output."""
    if path.stem in IN_SUBPROCESS:
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
        r = subprocess.run([sys.executable, "-m", "fmu_gearbox", "sweep", str(path), "--ci",
                            "-o", str(out)], capture_output=True, text=True, env=env,
                           cwd=ROOT, timeout=600)
        assert r.returncode == 0, (r.stdout + r.stderr)[-2000:]
        return r.stdout
    from fmu_gearbox.cli import main

    rc = main(["sweep", str(path), "--ci", "--workers", "0", "-o", str(out), "--no-progress"])
    text = capsys.readouterr().out
    assert rc == 0, text[-2000:]
    return text


def check_png(p: Path) -> None:
    """A real PNG with something drawn: signature, > 20 kB, and not one flat colour."""
    import matplotlib.image as mpimg

    data = p.read_bytes()
    assert data[:8] == PNG_SIGNATURE, f"{p} is not a PNG"
    assert len(data) > 20_000, f"{p}: only {len(data)} bytes"
    img = mpimg.imread(p)[..., :3]
    ink = np.any(np.abs(img - img[0, 0]) > 0.1, axis=-1).mean()
    assert ink > 0.02, f"{p}: {ink:.1%} of the pixels differ from the background"


def test_every_shipped_sweep_has_a_ci_variant():
    assert len(SWEEPS) == 11, [p.name for p in SWEEPS]
    for p in SWEEPS:
        with open(p, "rb") as f:
            assert "ci" in tomllib.load(f), f"{p.name}: no [ci] table for the reduced run"


@pytest.mark.parametrize("path", SWEEPS, ids=[p.stem for p in SWEEPS])
def test_shipped_sweep_end_to_end(path, tmp_path, capsys):
    with open(path, "rb") as f:
        raw = tomllib.load(f)
    name = raw["sweep"].get("name", path.stem)
    out = tmp_path / "out"
    stdout = run_cli(path, out, capsys)

    # the table: one row per listed case, in file order, all ok, finite numbers
    df = pd.read_csv(out / "results.csv")
    want = expected_cases(raw)
    assert len(df) == len(want)
    for col in want:
        np.testing.assert_allclose(df[col].to_numpy(float), want[col].to_numpy(), rtol=1e-9)
    assert (df["status"] == "ok").all(), df[["status", "error"]]
    assert df["error"].isna().all()
    num = df.drop(columns=["case", "error"]).select_dtypes("number")
    assert num.shape[1] >= 5, list(df.columns)
    bad = [c for c in num if not np.isfinite(num[c].to_numpy(float)).all()]
    assert not bad, f"non-finite values in {bad}"
    assert len(pd.read_parquet(out / "results.parquet")) == len(df)

    # the plots: every file the command reports exists; <name>.png and the plot's tables
    reported = [Path(line.split("plot ", 1)[1]) for line in stdout.splitlines()
                if line.strip().startswith("plot ")]
    assert out / f"{name}.png" in reported, stdout
    for f in reported:
        assert f.is_file() and f.stat().st_size > 0, f
    check_png(out / f"{name}.png")
    kind = raw.get("plot", {}).get("kind", raw["sweep"].get("plot"))
    for extra in PLOT_FILES[kind]:
        t = pd.read_csv(out / extra)
        per_case = extra != "statistics.csv"  # (one row of statistics over all cases)
        assert len(t) >= (len(df) - 1 if per_case else 1)
        assert np.isfinite(t.select_dtypes("number")).all().all()

    FACTS.get(name, FACTS.get(kind))(df, raw, out)


def _modal_facts(df: pd.DataFrame, raw: dict, out: Path) -> None:
    # K(k) = K_0 + k B with B positive semi-definite (the swept bearings): for k2 > k1,
    # K(k1) <= K(k2) <= (k2/k1) K(k1), so by the min-max theorem every sorted frequency obeys
    # 1 <= f_i(k2) / f_i(k1) <= sqrt(k2 / k1)
    f = df[[c for c in df.columns if c.startswith("f_hz[")]].to_numpy(float)
    k = df[raw["parameter"][0]["column"]].to_numpy(float)
    assert np.all(np.diff(k) > 0) and f.shape[1] == df["n_modes"].iloc[0]
    ratio = f[1:] / f[:-1]
    assert np.all(ratio >= 1 - 1e-9)
    assert np.all(ratio <= np.sqrt(k[1:] / k[:-1])[:, None] * (1 + 1e-9))
    # the stiffness reaches the model: with every bearing swept the lowest bearing-governed
    # pair (f_hz[2], f_hz[3]; f_hz[1] is the generator-side flange mode) rises more than 2x in
    # the first decade; with the planet bearings only, some mode does
    if raw["sweep"]["name"] == "frequencies_vs_bearing_stiffness":
        assert ratio[0, 1] > 2.0 and ratio[0, 2] > 2.0
    else:
        assert ratio[0].max() > 2.0


def _load_sharing_facts(df: pd.DataFrame, raw: dict, out: Path) -> None:
    # the three planets together carry the static torque (balance), at every stiffness
    for m in ("sp", "rp"):
        tot = df[[f"dyn.mean_F_{m}[{j}]" for j in (1, 2, 3)]].sum(axis=1)
        np.testing.assert_allclose(tot, 3 * df["dyn.F_static"], rtol=2e-3)
    k_eq = raw["fixed"]["support.planet.kx"] if "fixed" in raw else 1e9  # 95 rpm: config 1e9
    eq = df.loc[np.isclose(df["k_planet1"], k_eq)].iloc[0]
    assert eq["dyn.K_gamma_sp"] == pytest.approx(1.0, abs=1e-4)  # equal bearings: equal shares
    soft, stiff = df.iloc[0], df.iloc[-1]
    assert soft["dyn.mean_F_sp[1]"] < eq["dyn.mean_F_sp[1]"] < stiff["dyn.mean_F_sp[1]"]


def _speed_facts(df: pd.DataFrame, raw: dict, out: Path) -> None:
    # f_m = z_r w_c / 2 pi, w_c = factor x listed sun speed (carrier speed-driven)
    z_r = 70  # configs/seed000_14_28_70_helical.toml
    (par,) = raw["parameter"]
    w_c = par["factor"] * df["sun_speed"].to_numpy(float)
    np.testing.assert_allclose(df["dyn.f_mesh"], z_r * w_c / (2 * math.pi), rtol=1e-6)
    # torque balance: the planets' cycle-mean sun-mesh force is the static force
    mean = df[[f"dyn.mean_F_sp[{j}]" for j in (1, 2, 3)]].mean(axis=1)
    np.testing.assert_allclose(mean, df["dyn.F_static"], rtol=2e-3)
    assert (df["dyn.factor"] >= 1.0).all() and (df["dyn.S_ext"] > 0).all()


def _face_load_facts(df: pd.DataFrame, raw: dict, out: Path) -> None:
    # the planets together carry the static torque (balance), in every case
    tot = df[[f"dyn.mean_F_sp[{j}]" for j in (1, 2, 3)]].sum(axis=1)
    np.testing.assert_allclose(tot, 3 * df["dyn.F_static"], rtol=2e-3)
    for m in ("sp", "rp"):
        k = df.pivot(index="f_Hbeta", columns="crowning", values=f"kpi.K_Hbeta_{m}_end")
        assert (k.to_numpy() >= 1.0).all()
        # uncrowned: in full contact the peak load moves linearly with the net mismatch, so
        # K_Hbeta changes monotonically across the listed f; the helical tilting couple turns
        # each planet about its tangential axis, which misaligns its sun and ring meshes in
        # opposite senses (their normals' radial components have opposite signs)
        plain = k[0.0].to_numpy()
        assert np.all(np.diff(plain) < 0) if m == "sp" else np.all(np.diff(plain) > 0)
        # at the most misaligned setting the net mismatch is far above 0.73 C_beta: crowning
        # lowers K_Hbeta there (issue 14's closed forms)
        worst = int(np.argmax(plain))
        assert k.iloc[worst, 1] < plain[worst]


def _kgamma_pin_facts(df: pd.DataFrame, raw: dict, out: Path) -> None:
    # sun torque shared by the planets; no error: equal shares; a floating sun with three
    # planets: equal shares for any single pin error; a fixed sun: a forward pin loads planet 1
    tot = df[[f"dyn.mean_F_sp[{j}]" for j in (1, 2, 3)]].sum(axis=1)
    np.testing.assert_allclose(tot, 3 * df["dyn.F_static"], rtol=2e-3)
    for _, r in df.iterrows():
        if r["pin_t"] == 0 or r["k_sun"] == 0:
            assert r["kpi.K_gamma_end"] == pytest.approx(1.0, abs=1e-4)
        else:
            assert r["kpi.K_gamma_end"] > 1.05
            assert r["dyn.mean_F_sp[1]"] > r["dyn.mean_F_sp[2]"]


def _histogram_facts(df: pd.DataFrame, raw: dict, out: Path) -> None:
    y = raw["plot"]["y"]
    st = pd.read_csv(out / "statistics.csv").iloc[0]
    assert st["n"] == len(df) and st["max"] == pytest.approx(df[y].max(), rel=1e-8)
    assert (df[y] >= 1.0).all() and df[y].nunique() == len(df)  # seeds give other draws


def _spectrum_facts(df: pd.DataFrame, raw: dict, out: Path) -> None:
    # a run-out puts lines at k f_m +- its rotation frequency into the series it is listed
    # for; the ideal case (all run-outs 0) has none there
    sb = pd.read_csv(out / "sidebands.csv")
    # the once-per-turn line itself (k = 0) in every series, the sidebands (k = 1) in the
    # carrier-frame mesh forces (in the housing frame the ideal set's mesh harmonics are
    # themselves split to k f_m +- f_c)
    on = sb[sb["active"] & ((sb["k"] == 0) | ((sb["k"] == 1) & sb["series"].str.startswith("mesh.")))]
    assert len(on) > 0
    for _, r in on.iterrows():
        ref = sb[(~sb["active"]) & (sb["series"] == r["series"]) & (sb["column"] == r["column"])
                 & (sb["k"] == r["k"]) & (sb["sign"] == r["sign"])]
        assert r["amplitude"] > 10 * ref["amplitude"].max(), (r, ref)


def _tip_relief_facts(df: pd.DataFrame, raw: dict, out: Path) -> None:
    # f_m = z_r w_c / 2 pi (z_r = 70, configs/seed000_14_28_70_spur_table6.toml) and the torque
    # balance in every case; the trend itself (relief lowers S) is tests/test_validation.py's
    w_c = raw["parameter"][0]["factor"] * df["sun_speed"].to_numpy(float)
    np.testing.assert_allclose(df["dyn.f_mesh"], 70 * w_c / (2 * math.pi), rtol=1e-6)
    assert (df["dyn.factor"] >= 1.0).all() and (df["dyn.S_ext"] > 0).all()



def _rim_facts(df: pd.DataFrame, raw: dict, out: Path) -> None:
    # the mesh in series with the rim is softer than the mesh alone, and stiffer with a thicker
    # rim; the tooth mesh itself changes through its load distribution only: a thin rim's slope
    # along the path of contact (every cell on the rim at its own point) moves load off the
    # tip-relief cells (-5.5 % at 40 mm in the CI window, -3 % in the full sweep), a thicker
    # rim never softens it (0.2 %: cycle-mean rounding), and it stays within 10 %; every planet's
    # sun and ring meshes carry the same cycle-mean force (its balance), so the two K_gamma
    # agree; the pin error loads planet 1 (K_gamma > 1) and a thinner rim gives way under it
    # (a flatter K_gamma: seed 000's finding for flexible rims)
    d = df.sort_values("rim_thickness")
    assert (d["dyn.k_rp_eff"] < d["dyn.k_rp"]).all()
    assert np.all(np.diff(d["dyn.k_rp_eff"].to_numpy()) > 0)
    k = d["dyn.k_rp"].to_numpy(float)
    assert np.all(np.diff(k) > -2e-3 * k.max()) and k.min() > 0.9 * k.max()
    np.testing.assert_allclose(d["dyn.K_gamma_sp"], d["dyn.K_gamma_rp"], rtol=1e-3)
    assert (d["dyn.K_gamma_sp"] > 1.005).all()
    assert np.all(np.diff(d["dyn.K_gamma_sp"].to_numpy()) > 0)
    assert (d["dyn.factor"] >= 1.0).all()


FACTS = {"rim_thickness": _rim_facts, "modal_vs_stiffness": _modal_facts, "load_sharing": _load_sharing_facts,
         "speed_response": _speed_facts, "curves": _kgamma_pin_facts,
         "histogram": _histogram_facts, "spectrum": _spectrum_facts,
         "lines": _face_load_facts, "tip_relief_vs_speed": _tip_relief_facts}
