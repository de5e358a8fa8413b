"""The flexible ring's coupling (issue 15 part B): config edge, moving attachment, balance,
stiff-rim limit, rigid default, state save/restore, the FMU adapter.

The rim is model/ring_rim.py's (curved Timoshenko elements, reduced); the moving-attachment
check compares with its unreduced static solution (ring_rim.rim_static), which knows nothing
of the reduction, the attachment tables or the kernel."""
from __future__ import annotations

import numpy as np
import pytest

from conftest import ref_raw
from fmu_gearbox.analysis.damping import build_model
from fmu_gearbox.analysis.modal import modal_analysis
from fmu_gearbox.config import parse_config
from fmu_gearbox.errors import ConfigError
from fmu_gearbox.model import ring_flex, ring_rim
from fmu_gearbox.sim.solver import FlangeInputs, Simulator

RIM = dict(model="flexible", rim_thickness=0.08, n_supports=12, support_k_radial=1e9,
           support_k_tangential=5e9, support_k_axial=8e9, n_modes=40)
TAU_C = 1.1e6  # N m on the carrier (half of rated 2.2 MW at 2 rad/s)


def flex_raw(**ring) -> dict:
    raw = ref_raw()
    raw["ring"] = {**RIM, **ring}
    return raw


def inputs(model) -> FlangeInputs:
    return FlangeInputs(carrier_w=2.0, sun_tau=-TAU_C / model.kin.ratio)


def out(sim, y, name):
    return y[sim.names.index(name)]


# --- config edge ----------------------------------------------------------------------
@pytest.mark.parametrize("ring, words", [
    ({"model": "elastic"}, ("ring.model", "'elastic'", "rigid, flexible")),
    ({"model": "rigid", "rim_thickness": 0.05}, ("rim_thickness", "flexible")),
    ({**RIM, "rim_thickness": -0.01}, ("ring.rim_thickness", "-0.01", "non-negative")),
    ({**RIM, "n_supports": 2}, ("ring.n_supports", "2", ">= 3")),
    ({**RIM, "support_k_axial": 0.0}, ("ring.support_k_axial", "0.0", "positive")),
    ({**RIM, "foundation_k_radial": 1e9}, ("ring.foundation_k_radial", "either")),
    ({**RIM, "n_modes": 1000}, ("ring.n_modes", "1000", "3 * elements")),
    ({**RIM, "modal_damping_ratio": 1.5}, ("ring.modal_damping_ratio", "1.5", "< 1")),
    ({**RIM, "attachment": "nodes"}, ("ring.attachment", "'nodes'", "zone, pitch_point")),
    ({"model": "flexible", "rim_thickness": 0.08, "n_supports": 0,
      "foundation_k_radial": 1e9, "foundation_k_tangential": 1e9},
     ("ring.foundation_k_axial", "0.0", "foundation")),
])
def test_ring_config_messages_name_field_value_rule(ring, words):
    raw = ref_raw()
    raw["ring"] = ring
    with pytest.raises(ConfigError) as e:
        parse_config(raw)
    for w in words:
        assert w in str(e.value), (w, str(e.value))


def test_rigid_ring_explicit_is_bit_identical_to_no_ring_section():
    """model = "rigid" is the model without a [ring] section: same matrices, same run."""
    raw = ref_raw()
    a = build_model(parse_config(raw))
    raw["ring"] = {"model": "rigid"}
    b = build_model(parse_config(raw))
    assert a.rim is None and b.rim is None
    for k in ("M", "K", "C", "fl_G"):
        assert np.array_equal(getattr(a, k), getattr(b, k))
    ya, yb = [], []
    for m, ys in ((a, ya), (b, yb)):
        sim = Simulator(m)
        ys.append(sim.initialize(0.0, inputs(m)))
        for i in range(1, 11):
            ys.append(sim.advance(i * 1e-3, inputs(m)))
        assert len(sim.names) == len(ys[0])
    assert np.array_equal(np.array(ya), np.array(yb))


# --- statics --------------------------------------------------------------------------
@pytest.fixture(scope="module")
def flex_model():
    return build_model(parse_config(flex_raw()))


def test_static_balance_support_reactions(flex_model):
    """At the loaded static equilibrium the rim's support reactions balance the applied
    torques (ring.tau = carrier.tau + sun.tau) and the bodies' forces (sun + carrier
    bearings + ring supports = 0, no gravity), to 1e-6 of the load."""
    m = flex_model
    sim = Simulator(m)
    y = sim.initialize(0.0, inputs(m))
    ring_tau = out(sim, y, "ring.tau")
    assert abs(ring_tau - (out(sim, y, "carrier.tau") + out(sim, y, "sun.tau"))) < 1e-6 * TAU_C
    ns = len(m.rim.support_angles)
    ft = np.array([out(sim, y, f"ring.support[{k}].F_t") for k in range(1, ns + 1)])
    fr = np.array([out(sim, y, f"ring.support[{k}].F_r") for k in range(1, ns + 1)])
    # the supports' moment about the axis is the ring's torque reaction
    assert abs(m.rim.support_radius * ft.sum() + ring_tau) < 1e-6 * TAU_C
    fn = out(sim, y, "mesh.rp[1].F_n")
    th = m.rim.support_angles
    fx = (fr * np.cos(th) - ft * np.sin(th)).sum()
    fy = (fr * np.sin(th) + ft * np.cos(th)).sum()
    for c, f_ring in (("x", fx), ("y", fy)):
        total = out(sim, y, f"bearing.s.F_{c}") + out(sim, y, f"bearing.c.F_{c}") + f_ring
        assert abs(total) < 1e-6 * fn, (c, total, fn)
        assert abs(out(sim, y, f"ring.F_{c}") - f_ring) < 1e-6 * fn


def _rim_under_cells(m, sim):
    """Independent check data: the unreduced rim (ring_rim.rim_matrices, a dense solve) under
    the model's own ring-mesh cell forces, each applied at its cell's position (carrier angle
    + the cell's angle on the path of contact, its radius) along the flank normal. Returns per
    drive ring flank (planet, cell weights f_i / sum f, the rim's approach at the cells
    along n in the unreduced solution, the model's rim approach there) and the unreduced
    rim's u_r at the planets' angles."""
    rf, fl = m.rim, m.flanks
    x = sim.state.x
    phi = x[m.i_phi]
    sim.cells_at(phi)
    sim.internal_forces(x, sim.state.v, 0.0)  # flank kinematics g (rim share included)
    cols, _, _, Gm = sim._rim
    nr, mm, n0 = len(rf.flanks), rf.n_modes, rf.n0
    eta = x[n0:n0 + mm]
    spec = rf.spec
    Kr, dofs = ring_rim.rim_matrices(spec)[1:]
    load = np.zeros(Kr.shape[0])
    cells = []
    for r, f in enumerate(rf.flanks):
        if fl.back[f]:
            continue
        g = sim.g[f]
        s, z, k, e = (a[f].ravel() for a in (sim.cs, sim.cz, sim.ck, sim.ce))
        d = g[0] + g[1] * s + g[2] * z - e - fl.gap[f]
        on = (d > 0) & (k > 0)
        fc = k[on] * d[on]  # quasi-static: the elastic cell force
        s = s[on]
        P, mh, n = fl.pitch_point[f][:2], fl.m_hat[f][:2], fl.normal[f][:2]
        X = P[None] + s[:, None] * mh[None]  # the cells' points (mesh_cells: X = P + s m)
        a = np.arctan2(X[:, 1], X[:, 0])
        n_r = n[0] * np.cos(a) + n[1] * np.sin(a)
        n_t = -n[0] * np.sin(a) + n[1] * np.cos(a)
        rad = np.hypot(X[:, 0], X[:, 1])
        for i in range(len(fc)):  # the approach is n . (u_ring - u_planet): ring pushed by -f n
            load += ring_rim._load_vector(spec, [phi + a[i]], -fc[i] * n_r[i], -fc[i] * n_t[i],
                                          rad[i])
        d_model = Gm[r] @ eta + x[n0 + mm + r] + (Gm[r + nr] @ eta) * s
        cells.append((int(fl.planet[f]), fc / fc.sum(), phi + a, n_r, n_t, rad, d_model))
    field = ring_rim.RimField(np.linalg.solve(Kr, load), dofs, np.zeros((0, 2)), spec)
    res = []
    for j, w, ang, n_r, n_t, rad, d_model in cells:
        u = np.array([field.at([ang[i]], rad[i])[0] for i in range(len(w))])
        res.append((j, w, n_r * u[:, 0] + n_t * u[:, 1], d_model))
    return res, field.at(np.asarray(m.planet_angles) + phi)[:, 0]


def test_moving_attachment_cells_against_the_unreduced_rim():
    """Turning slowly (0.1 rad/s), at three carrier angles (across a support spacing): the
    unreduced rim loaded by the model's own ring-mesh cell forces, each at its cell's
    position, gives at the cells the rim approach the model's zone attachment (modes, slope,
    residual) gives them: the force-weighted mean per flank within 1.5 % (measured -0.9 ..
    +0.8 %; the pitch-point attachment: +6.4 .. +11.1 %), cell by cell within 3 % RMS of it
    (1.0-2.2 %; pitch point 6.5-12 %), and the rim's radial deflection under each planet
    within 1.5 % (-0.6 .. +1.1 %; pitch point +6.5 .. +18.6 %)."""
    m = build_model(parse_config(flex_raw(modal_damping_ratio=0.05)))
    assert m.rim.slope  # the default attachment is the zone's
    sim = Simulator(m, h=2e-4)
    u = FlangeInputs(carrier_w=0.1, sun_tau=-TAU_C / m.kin.ratio)
    sim.initialize(0.0, u)
    t = 0.0
    checked = 0
    for t_end in (0.5, 2.0, 4.0):  # carrier at 0.05, 0.2, 0.4 rad (crosses support spacing)
        while t < t_end - 1e-12:
            t += 0.01
            y = sim.advance(t, u)
        flanks, ur_ref = _rim_under_cells(m, sim)
        assert len(flanks) == 3
        for j, w, d_ref, d_model in flanks:
            mean = w @ d_ref
            assert mean < -1e-5  # the rim gives way by tens of microns under each planet
            assert abs(w @ d_model / mean - 1.0) < 0.015, (j, w @ d_model, mean)
            rms = np.sqrt(w @ (d_model - d_ref) ** 2)
            assert rms < 0.03 * abs(mean), (j, rms, mean)
        got = np.array([out(sim, y, f"ring.u_r_at_p[{j}]") for j in range(1, 4)])
        assert np.abs(ur_ref).max() > 1e-5
        assert np.abs(got / ur_ref - 1.0).max() < 0.015, (got, ur_ref)
        checked += 1
    assert checked == 3


# --- stiff-rim limit ------------------------------------------------------------------
def _rigid_equivalent(raw_flex: dict, model_flex) -> dict:
    """The rigid-ring config with the rim's condensed supports and its mass and polar
    inertia."""
    rf = model_flex.rim
    raw = ref_raw()
    raw["supports"]["ring"] = list(ring_flex.condensed_ring_supports(
        parse_config(raw_flex), rf.support_radius))
    spec = rf.spec
    mu = spec.rho * spec.thickness * spec.width + spec.tooth_mass_per_length
    R = spec.radius_neutral
    ring_body = model_flex.masses["ring"]
    # polar inertia of the rim in rigid rotation (u_t = R theta, psi = theta): the mass on
    # the neutral axis plus the section's and the teeth's rotary inertia per length
    j_rot = spec.rho * spec.width * spec.thickness ** 3 / 12.0 + spec.tooth_inertia_per_length
    raw.setdefault("bodies", {})["ring"] = {"mass": mu * 2 * np.pi * R,
                                            "j_polar": 2 * np.pi * R * (mu * R ** 2 + j_rot),
                                            "j_diam": ring_body.j_diam}
    raw_flex.setdefault("bodies", {})["ring"] = dict(raw["bodies"]["ring"])
    return raw


def test_stiff_rim_converges_to_rigid_ring_with_condensed_supports():
    """As the rim grows thicker the flexible model approaches the rigid ring on the condensed
    supports (with the rim's mass and polar inertia): the system frequencies below 200 Hz
    (below the thick rim's lowest flexural mode), the static mesh forces and the load
    sharing. The error must shrink with thickness and be small for the thickest rim.
    (A thicker rim also has a larger neutral radius and mass: its flexural frequencies grow
    only ~ h / R^2, so the limit is approached slowly.)"""
    errs = []
    for h in (0.08, 0.5, 1.0):
        rawf = flex_raw(rim_thickness=h, n_modes=30)
        rawr = _rigid_equivalent(rawf, build_model(parse_config(rawf)))
        mf = build_model(parse_config(rawf))
        mr = build_model(parse_config(rawr))
        fr = modal_analysis(mr).frequency_hz
        ff = modal_analysis(mf).frequency_hz
        sel = fr[(fr > 1.0) & (fr < 200.0)]
        assert len(sel) == 5  # rotational 2.7 Hz, two translational pairs
        fe = max(np.abs(ff - f).min() / f for f in sel)  # nearest flexible frequency
        ys = []
        for m in (mf, mr):
            sim = Simulator(m)
            y = sim.initialize(0.0, inputs(m))
            ys.append(np.array([out(sim, y, f"mesh.rp[{j}].F_n") for j in (1, 2, 3)] +
                               [out(sim, y, f"kpi.load_share[{j}]") for j in (1, 2, 3)]))
        fe_mesh = np.abs(ys[0][:3] - ys[1][:3]).max() / ys[1][:3].max()
        fe_share = np.abs(ys[0][3:] - ys[1][3:]).max()
        errs.append((fe, fe_mesh, fe_share))
    e = np.array(errs)
    assert np.all(np.diff(e[:, 0]) < 0) and e[-1, 0] < 0.005, errs
    assert np.all(np.diff(e[:, 1]) < 0) and e[-1, 1] < 1e-3, errs
    assert e[-1, 2] < 1e-3, errs


# --- state ----------------------------------------------------------------------------
def test_save_restore_bit_identical(flex_model):
    m = flex_model
    sim = Simulator(m)
    sim.initialize(0.0, inputs(m))
    for i in range(1, 6):
        sim.advance(i * 1e-3, inputs(m))
    s = sim.get_state()
    ya = [sim.advance(5e-3 + i * 1e-3, inputs(m)) for i in range(1, 6)]
    sim.set_state(s)
    yo = sim.outputs()
    yb = [sim.advance(5e-3 + i * 1e-3, inputs(m)) for i in range(1, 6)]
    assert np.array_equal(np.array(ya), np.array(yb))
    assert np.all(np.isfinite(yo))
    assert np.any(s.x[m.rim.n0:] != 0.0)  # the modal coordinates are part of the state


# --- FMU adapter (the FMU's behaviour without pythonfmu) --------------------------------
def _adapter(raw):
    from fmu_gearbox.fmu.adapter import GearboxAdapter, make_build_info
    ad = GearboxAdapter(make_build_info(raw))
    assert ad.failed is None
    ad.set_value("carrier.w_in", 2.0)
    ad.set_value("sun.tau_in", -TAU_C / (1 + 89 / 19))
    return ad


def test_fmu_adapter_parameters_outputs_and_state():
    """The flexible ring's FMU parameters change the rim (and its reduction) at
    initialization; its outputs are in the variable table; a saved state (modal coordinates
    included, also through pickle: serializeFMUstate) continues bit-identically."""
    import pickle
    raw = flex_raw()
    ad = _adapter(raw)
    names = [v.name for v in ad.params]
    for p in ("ring.rim_thickness", "ring.support_k_radial", "ring.support_k_tangential",
              "ring.support_k_axial"):
        assert p in names
    onames = [v.name for v in ad.outputs]
    assert "ring.support[12].F_t" in onames and "ring.u_r_at_p[3]" in onames
    assert ad.get_value("ring.rim_thickness") == pytest.approx(0.08)
    assert ad.exit_initialization(), ad.messages
    u0 = ad.get_value("ring.u_r_at_p[1]")
    # the parameters set before initialization are the config's values (a new reduction):
    # the initial outputs are those of the config with the changed rim and supports
    ad2 = _adapter(raw)
    ad2.set_value("ring.rim_thickness", 0.05)
    ad2.set_value("ring.support_k_radial", 2e9)
    assert ad2.exit_initialization(), ad2.messages
    m = build_model(parse_config(flex_raw(rim_thickness=0.05, support_k_radial=2e9)))
    sim = Simulator(m)
    y = sim.initialize(0.0, inputs(m))
    for k in ("ring.u_r_at_p[1]", "ring.support[1].F_r", "mesh.rp[2].F_n"):
        assert ad2.get_value(k) == pytest.approx(out(sim, y, k), rel=1e-9, abs=1e-15), k
    assert ad2.get_value("ring.u_r_at_p[1]") != u0
    t = 0.0
    for _ in range(3):
        assert ad.do_step(t, 1e-3)
        t += 1e-3
    s = ad.get_state()
    blob = pickle.dumps(s)
    runs = []
    for state in (None, s, pickle.loads(blob)):
        if state is not None:
            ad.set_state(state)
        tt = t
        ys = []
        for _ in range(3):
            assert ad.do_step(tt, 1e-3)
            tt += 1e-3
            ys.append(ad.y.copy())
        runs.append(np.array(ys))
    assert np.array_equal(runs[0], runs[1]) and np.array_equal(runs[0], runs[2])
    assert len(runs[0][0]) == len(onames)


# --- the built FMU ------------------------------------------------------------------------
def test_flexring_fmu_validates_runs_and_restores_bit_identically(tmp_path):
    """configs/wt_2p2MW_stage1_flexring.toml as an FMU: fmpy validate is clean, the rim's
    parameters and outputs are in the model description, a rim parameter set in
    Initialization Mode changes the initial outputs, and getFMUstate / setFMUstate continue
    bit-identically (the modal and residual coordinates are part of the state)."""
    import sys
    from pathlib import Path

    from fmpy import extract
    from fmpy.validation import validate_fmu
    root = Path(__file__).resolve().parent.parent
    sys.path.insert(0, str(root))
    import build_fmu
    from test_fmu import Instance
    fmu = build_fmu.build(config=root / "configs" / "wt_2p2MW_stage1_flexring.toml",
                          out=tmp_path / "flex.fmu")
    assert validate_fmu(str(fmu)) == []
    unz = extract(str(fmu), str(tmp_path / "unz"))
    start = {"carrier.w_in": 2.0, "sun.tau_in": -TAU_C / (1 + 89 / 19)}
    ys = {}
    for h_rim in (0.08, 0.06):
        a = Instance(fmu, unz, f"a{h_rim}")
        assert "ring.support[12].F_t" in a.vr and "ring.u_r_at_p[3]" in a.vr
        a.fmu.setupExperiment(startTime=0.0)
        a.fmu.enterInitializationMode()
        a.set(**{"ring.rim_thickness": h_rim, **start})
        a.fmu.exitInitializationMode()
        ys[h_rim] = a.get("ring.u_r_at_p[1]")[0]
        for _ in range(5):
            assert a.step(1e-3) == 0
        outs = ("mesh.rp[1].F_n", "ring.u_r_at_p[2]", "ring.support[3].F_t", "ring.tau")
        s = a.fmu.getFMUstate()
        t0 = a.t
        for _ in range(5):
            a.step(1e-3)
        y1 = a.get(*outs)
        a.fmu.setFMUstate(s)
        a.t = t0
        for _ in range(5):
            a.step(1e-3)
        assert a.get(*outs) == y1
        a.fmu.terminate()
        a.fmu.freeInstance()
    assert ys[0.06] != ys[0.08]


def test_modal_families_carry_the_rim_share(flex_model):
    """The modal table's ring-in-plane modes are those with at least half of their kinetic
    energy in the rim's coordinates (the JSON's rim_share); the shares are fractions of the
    whole kinetic energy; the rim's lowest flexural pair shows up as a degenerate pair."""
    rows = modal_analysis(flex_model).table()
    rim = [r for r in rows if r["family"] == "ring-in-plane"]
    assert len(rim) > 10
    for r in rows:
        if r["frequency_hz"] < 1e-6:
            continue
        assert (r["rim_share"] >= 0.5) == (r["family"] == "ring-in-plane"), r
        assert sum(r["kinetic"].values()) == pytest.approx(1.0, abs=1e-9)
    assert any(r["multiplicity"] == 2 for r in rim)


def test_static_balance_on_a_foundation():
    """The same balance with the rim on an elastic foundation all round (n_supports = 0: no
    support outputs; ring.tau, ring.F_x, ring.F_y are the foundation's resultant, integrated
    over the attachment grid), to 1e-6."""
    raw = flex_raw(n_supports=0, support_k_radial=0.0, support_k_tangential=0.0,
                   support_k_axial=0.0, foundation_k_radial=2e9, foundation_k_tangential=1e10,
                   foundation_k_axial=1e10)
    m = build_model(parse_config(raw))
    sim = Simulator(m)
    y = sim.initialize(0.0, inputs(m))
    assert not any(n.startswith("ring.support[") for n in sim.names)
    ring_tau = out(sim, y, "ring.tau")
    assert abs(ring_tau - (out(sim, y, "carrier.tau") + out(sim, y, "sun.tau"))) < 1e-6 * TAU_C
    fn = out(sim, y, "mesh.rp[1].F_n")
    for c in ("x", "y"):
        total = out(sim, y, f"bearing.s.F_{c}") + out(sim, y, f"bearing.c.F_{c}") + \
            out(sim, y, f"ring.F_{c}")
        assert abs(total) < 1e-6 * fn, (c, total)


def test_modal_damping_fitted_modes_and_rim_modes():
    """configs/wt_2p2MW_stage1_flexring.toml: the modes without rim motion (rim kinetic and
    strain-energy shares < 1 %: a mesh mode with 0.5 % of its kinetic but 1.5 % of its strain
    energy in the rim, at 471 Hz, has 1.50 times the ratio) keep the fitted damping.ratio (median within 2 %, none above 1.5 times it); the
    rim's modes (share >= 90 %) carry their own modal damping ratio (within -10 / +50 %: the
    meshes and supports add theirs)."""
    from pathlib import Path

    from fmu_gearbox.analysis.damping import modal_damping_ratios
    from fmu_gearbox.config import load_config
    cfg = load_config(Path(__file__).resolve().parent.parent / "configs" /
                      "wt_2p2MW_stage1_flexring.toml")
    m = build_model(cfg)
    f, zeta = modal_damping_ratios(m)
    res = modal_analysis(m)
    share = res.kinetic["rim"]
    elastic = f > 1e-6 * f.max()
    sys_ = elastic & (share < 0.01) & (res.strain["ring.rim"] < 0.01)
    rim = elastic & (share >= 0.9)
    assert sys_.sum() >= 8 and rim.sum() >= 10
    r = zeta[sys_] / cfg.damping_ratio
    assert np.median(r) == pytest.approx(1.0, abs=0.02) and r.max() < 1.5
    q = zeta[rim] / cfg.ring.modal_damping_ratio
    assert q.min() > 0.9 and q.max() < 1.5, (q.min(), q.max())


def test_realistic_flexring_config_loads_balances_and_steps():
    """configs/wt_2p2MW_stage1_realistic_flexring.toml (issue 19's realistic model with the
    flexible ring) is the realistic config with the flexring config's [ring]: it builds a rim
    with its errors, micro-geometry and gravity; at the rated static equilibrium the rim's
    supports carry the torque reaction (ring.tau = carrier.tau + sun.tau, support moment
    = -ring.tau, to 1e-6 of the load: gravity has no moment about the axis), the pin errors
    share the load unequally, and a 2 ms step stays finite and near that balance."""
    from pathlib import Path

    from fmu_gearbox.config import load_config
    root = Path(__file__).resolve().parent.parent / "configs"
    cfg = load_config(root / "wt_2p2MW_stage1_realistic_flexring.toml")
    real = load_config(root / "wt_2p2MW_stage1_realistic.toml")
    flex = load_config(root / "wt_2p2MW_stage1_flexring.toml")
    assert cfg.ring == flex.ring and cfg.errors == real.errors and cfg.mesh == real.mesh
    m = build_model(cfg)
    assert m.rim is not None and m.rim.n_modes == 50 and len(m.rim.support_angles) == 12
    assert np.linalg.norm(m.gravity) > 9.0 and m.errors.has_pin
    sim = Simulator(m)
    tau_c = 1.05e6
    inp = FlangeInputs(carrier_w=2.0 * np.pi / 3.0, sun_tau=-tau_c / m.kin.ratio)
    y = sim.initialize(0.0, inp)
    ring_tau = out(sim, y, "ring.tau")
    assert abs(ring_tau - (out(sim, y, "carrier.tau") + out(sim, y, "sun.tau"))) < 1e-6 * tau_c
    ft = sum(out(sim, y, f"ring.support[{k}].F_t") for k in range(1, 13))
    assert abs(m.rim.support_radius * ft + ring_tau) < 1e-6 * tau_c
    shares = [out(sim, y, f"kpi.load_share[{j}]") for j in (1, 2, 3)]
    assert abs(sum(shares) - 3.0) < 1e-6 and max(shares) - min(shares) > 0.01
    y = sim.advance(2e-3, inp)
    assert np.all(np.isfinite(y))
    ring_tau = out(sim, y, "ring.tau")
    assert abs(ring_tau - (out(sim, y, "carrier.tau") + out(sim, y, "sun.tau"))) < 0.02 * tau_c


def test_constant_stiffness_meshes_attach_at_the_pitch_point():
    """mesh.model = "iso6336": the cells are fixed at the pitch point (s = kappa z), so the zone
    attachment falls back to the pitch point's (no slope rows; the point-load residual), and the
    constant terms equal those of an explicit attachment = "pitch_point"."""
    raw = flex_raw()
    raw["mesh"] = {**raw.get("mesh", {}), "model": "iso6336"}
    zone = build_model(parse_config(raw)).rim
    raw["ring"] = {**raw["ring"], "attachment": "pitch_point"}
    pitch = build_model(parse_config(raw)).rim
    assert not zone.slope and not pitch.slope
    np.testing.assert_array_equal(zone.tab, pitch.tab)
    np.testing.assert_array_equal(zone.ctab, pitch.ctab)
