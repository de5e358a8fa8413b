"""Gear-set configuration files (TOML) -> validated dataclasses. The schema is in docs/config.md.

This is an edge: unit suffixes in key names (``_mm``, ``_deg``, ``_rpm``) are converted to SI
here and nowhere else. Unknown keys are errors (a typo must not silently fall back to a
default). Two ways to describe a stage:

* ``[gear]`` — full gear data; geometry, mesh stiffness and masses are derived (layers 1–2);
* ``[lumped]`` — published lumped parameters (masses, inertias, constant mesh stiffnesses,
  operating pressure angles, base radii); no gear geometry is needed.

Every derived quantity can be overridden (``[bodies.*]``, ``[mesh]`` stiffness values, ...).
"""
from __future__ import annotations

import copy
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from .config_design import DesignData, parse_design
from .errors import ConfigError
from .gears.geometry import GearData
from .gears.material import Material
from .units import DEG, MM

BODY_NAMES = ("sun", "ring", "carrier", "planet")
FLANGE_MODES = {"speed": 1, "torque": 2, "free": 0}  # mode -> code (solver, FMU)
# rules of the validators below, named so that the FMU declares the same ones as min/max
# (fmu.interface); a range (lo, hi) is inclusive unless its name says BELOW
SUN_HANDS = {"right": 1, "left": -1}
POISSON_MIN, POISSON_BELOW = 0.0, 0.5  # 0 <= nu < 0.5
MESH_MODELS = ("potential_energy", "iso6336", "constant")
MESH_SLICES_RANGE = (1, 200)
DAMPING_RATIO_MIN, DAMPING_RATIO_BELOW = 0.0, 1.0  # 0 <= ratio < 1
SOLVER_SCHEMES = ("newmark", "hht")
HHT_ALPHA_MIN, HHT_ALPHA_MAX = -1.0 / 3.0, 0.0
INPUT_HOLDS = ("linear", "zero")
PITCH_CLASS_RANGE = (0, 11)  # ISO 1328-1:2013 classes 1..11, 0 = none


@dataclass(frozen=True)
class BodyOverride:
    """Optional mass [kg], polar and diametral inertia [kg m^2] of a body."""

    mass: float | None = None
    j_polar: float | None = None
    j_diam: float | None = None


@dataclass(frozen=True)
class Flange:
    """Input/output flange. mode: 'speed' (speed in, shaft torque out), 'torque' (torque in
    on an external inertia, speed out) or 'free' (no connection)."""

    mode: str
    shaft_stiffness: float  # N m/rad
    shaft_damping: float | None = None  # N m s/rad; None -> from the damping ratio
    external_inertia: float = 0.0  # kg m^2 (torque mode), at the flange speed


@dataclass(frozen=True)
class LumpedData:
    """Published lumped parameters (no gear geometry). Radii in m, angles in rad."""

    n_planets: int
    carrier_radius: float
    base_radius_sun: float
    base_radius_planet: float
    base_radius_ring: float
    pressure_angle_sp: float
    pressure_angle_rp: float
    k_sp: float
    k_rp: float
    base_helix_angle: float = 0.0
    sun_hand: int = 1
    planet_angles: tuple[float, ...] | None = None
    z_sun: int | None = None
    z_planet: int | None = None
    z_ring: int | None = None
    face_width: float = 0.0  # only used for the K_H_beta output (one cell per mesh)


# Flank sides that carry micro-geometry: the planet's two sides are different flanks of its
# teeth (an idler: the side loaded in the sun mesh is not the one loaded in the ring mesh).
FLANK_SIDES = ("sun", "planet_sp", "planet_rp", "ring")
RELIEF_SHAPES = ("linear", "parabolic")
WINDUP_SIDES = {"z-": -1, "z+": 1}


@dataclass(frozen=True)
class FlankModification:
    """Micro-geometry of one gear's flank side, SI [m] (docs/model.md §3a).

    Profile: tip and root relief, depth at the tip / at the start of the active profile and
    length measured on the path of contact from that end, ``relief_shape`` linear or
    parabolic (depth x (1 - distance/length)^1 or ^2). Lead: crowning height at the face ends
    relative to mid-face (parabolic over the gear's face width), linear end relief of depth
    ``end_relief`` over ``end_relief_length`` from each face end.
    """

    tip_relief: float = 0.0
    tip_relief_length: float = 0.0
    root_relief: float = 0.0
    root_relief_length: float = 0.0
    relief_shape: str = "linear"
    crowning: float = 0.0
    end_relief: float = 0.0
    end_relief_length: float = 0.0

    @property
    def has_lead(self) -> bool:
        return self.crowning > 0.0 or (self.end_relief > 0.0 and self.end_relief_length > 0.0)


NO_MODIFICATION = FlankModification()


@dataclass(frozen=True)
class MeshOptions:
    model: str = "potential_energy"  # potential_energy | iso6336 | constant
    slices: int = 16
    k_sp: float | None = None  # constant model / override of the mean mesh stiffness [N/m]
    k_rp: float | None = None
    # micro-geometry per flank side (FLANK_SIDES); missing sides are unmodified
    flanks: dict[str, FlankModification] = field(default_factory=dict)
    # helix slope mismatch per mesh type along the contact normal [m]: -f/2 at z-, +f/2 at z+
    # (+ = more approach at z+) on the drive flanks
    f_Hbeta_sp: float = 0.0
    f_Hbeta_rp: float = 0.0
    # carrier wind-up: torsional stiffness between the carrier plates [N m/rad] (0 = rigid),
    # plate spacing [m] (0 = planet face width), side of the plate that takes the torque
    carrier_windup_stiffness: float = 0.0
    carrier_plate_spacing: float = 0.0
    carrier_windup_side: int = -1
    root_fillet_factor: float = 0.38  # rho_fP / m_n of the basic rack

    def flank(self, side: str) -> FlankModification:
        """Micro-geometry of a flank side (FLANK_SIDES)."""
        return self.flanks.get(side, NO_MODIFICATION)

    @property
    def tip_relief_sun(self) -> tuple[float, float]:
        m = self.flank("sun")
        return (m.tip_relief, m.tip_relief_length)

    @property
    def tip_relief_ring(self) -> tuple[float, float]:
        m = self.flank("ring")
        return (m.tip_relief, m.tip_relief_length)


@dataclass(frozen=True)
class SolverOptions:
    h: float = 1e-4  # internal step [s]
    scheme: str = "newmark"  # newmark (average acceleration) | hht
    hht_alpha: float = 0.0  # in [-1/3, 0]
    max_contact_iterations: int = 30
    input_hold: str = "linear"  # inputs within a communication step: linear | zero


@dataclass(frozen=True)
class PlanetErrors:
    """Manufacturing and mounting errors of one planet (all SI, 0 = ideal).

    pin_t, pin_r [m]: pin-hole position error, an offset of the bearing's rest position in the
    planet's carrier frame (tangential + in the direction of positive rotation, radial +
    outward). clearance [m]: radial clearance of the planet bearing (a circular dead zone).
    runout [m], runout_phase [rad]: eccentricity of the toothing relative to the bearing axis,
    at angle runout_phase from the planet's radial direction at carrier angle 0.
    pitch [m]: single pitch deviations per tooth (None: none).
    """

    pin_t: float = 0.0
    pin_r: float = 0.0
    clearance: float = 0.0
    runout: float = 0.0
    runout_phase: float = 0.0
    pitch: tuple[float, ...] | None = None


@dataclass(frozen=True)
class BodyErrors:
    """Run-out [m] (eccentricity of the toothing, or of the carrier's pin circle, relative to
    the body's rotation axis) at angle runout_phase [rad] from the x axis at carrier angle 0,
    and single pitch deviations per tooth [m] (None: none)."""

    runout: float = 0.0
    runout_phase: float = 0.0
    pitch: tuple[float, ...] | None = None


@dataclass(frozen=True)
class Errors:
    """The ``[errors]`` section (docs/errors.md). Default: the ideal gear set.

    pitch_class / pitch_seed: ISO 1328-1:2013 flank tolerance class (1..11, 0 = off) from which
    single pitch deviations are drawn for every gear without a pitch table.
    pin_tolerance / pin_seed: diameter [m] of a pin-hole position tolerance zone; every planet's
    pin error gets a random offset uniform in that circle (added to pin_t, pin_r).
    """

    sun: BodyErrors = BodyErrors()
    ring: BodyErrors = BodyErrors()
    carrier: BodyErrors = BodyErrors()
    planets: tuple[PlanetErrors, ...] = ()
    pitch_class: int = 0
    pitch_seed: int = 0
    pin_tolerance: float = 0.0
    pin_seed: int = 0

    @property
    def ideal(self) -> bool:
        """True if every error is zero (the model is then the errorless one)."""
        return self == Errors(planets=tuple(PlanetErrors() for _ in self.planets))


DAMPING_MODELS = ("modal", "element")


@dataclass(frozen=True)
class DampingOptions:
    """Damping by element class (docs/model.md "Damping"). ``model = "modal"`` (default):
    element damping fitted so that every mode of the mean system gets ``damping.ratio``
    (today's behaviour, seed 004's uniform 0.005). ``model = "element"``: each element class
    gets its own ratio of critical damping — mesh (on the mesh's torsional equivalent mass),
    bearing/support (on the body's mass or inertia) and shaft (on the shaft's two-inertia
    system) — and ``electrical`` [N m s/rad, at the sun flange speed] adds the generator's
    electrical damping across the sun shaft (0 where a generator FMU provides it)."""

    model: str = "modal"
    mesh_ratio: float = 0.05  # Kasuba & Evans 1981 range 0.03-0.17; 2-10 % in planetary models
    bearing_ratio: float = 0.02  # rolling-element bearings, 1-3 % (Kraemer 1993)
    shaft_ratio: float = 0.01  # steel shafts and couplings, material damping ~1 % (Lazan 1968)
    electrical: float = 0.0  # N m s/rad at the sun flange
    # the mesh element (docs/model.md §5c): "viscous" (c = eta k per cell, the default) or
    # "fractional" (seed 002: c_alpha D^alpha per flank, a Prony series of Maxwell elements
    # replacing the viscous mesh damping); c_alpha [N s^alpha/m] or, without it, tuned to the
    # viscous element's loss at mesh_tune_hz [Hz]
    mesh_model: str = "viscous"
    mesh_alpha: float = 0.5
    mesh_c_alpha: float | None = None
    mesh_tune_hz: float | None = None
    fractional_states: int = 10
    fractional_band_hz: tuple[float, float] = (10.0, 1.0e4)


MESH_DAMPING_MODELS = ("viscous", "fractional")
FRACTIONAL_STATES_RANGE = (2, 32)


@dataclass(frozen=True)
class LoadOptions:
    """Non-torque loads of the main shaft on the carrier (FMU inputs carrier.F_*_in,
    carrier.M_*_in, housing frame): ``axial_position`` [m] is the point on the gear axis
    where the force acts, measured from the carrier centre (+ towards the generator side)."""

    axial_position: float = 0.0


RING_MODELS = ("rigid", "flexible")
RING_ATTACHMENTS = ("zone", "pitch_point")  # ring-mesh cells on the rim: issue 15
RIM_ELEMENTS_MIN = 12  # fewer elements cannot resolve the n = 2..5 flexural waves (issue 15)
RIM_SUPPORTS_MIN = 3  # two supports leave the rim free to translate along their line


@dataclass(frozen=True)
class RingOptions:
    """The ``[ring]`` section (docs/model.md "Flexible ring"). ``model = "rigid"`` (default):
    the ring is one rigid body on ``[supports] ring`` (today's model, bit for bit).
    ``"flexible"``: the in-plane motion of the ring is that of a curved-beam rim
    (model/ring_rim.py) reduced to ``n_modes`` modal coordinates in the housing frame, on
    ``n_supports`` discrete supports at ``support_radius`` [m] with stiffnesses [N/m per
    support], or (``n_supports = 0``) on an elastic foundation [N/m per m of circumference];
    its axial and tilt motion stay the rigid ring body's, on the axial support stiffness.
    ``rim_thickness`` [m] is radial, from the ring's root circle outward. ``modal_damping_ratio``
    is an assumption (no measured value): 2 % of critical, the order of a bolted steel rim's
    structural damping (joint friction dominates; 1-3 % is the usual range)."""

    model: str = "rigid"
    rim_thickness: float = 0.0
    elements: int = 72
    n_modes: int = 50
    n_supports: int = 0
    support_radius: float = 0.0  # 0: the rim's outer surface
    support_k_radial: float = 0.0
    support_k_tangential: float = 0.0
    support_k_axial: float = 0.0
    foundation_k_radial: float = 0.0
    foundation_k_tangential: float = 0.0
    foundation_k_axial: float = 0.0
    modal_damping_ratio: float = 0.02
    attachment: str = "zone"

    @property
    def flexible(self) -> bool:
        return self.model == "flexible"


def _parse_ring(d: dict, gear) -> RingOptions:
    """Validate ``[ring]`` (lengths in mm or m, stiffnesses in N/m per support or per m)."""
    s = "ring"
    model = _take(d, "model", s, "rigid", kind=str)
    if model not in RING_MODELS:
        raise ConfigError(f"ring.model = {model!r} (rule: one of {', '.join(RING_MODELS)})")
    if model == "rigid":
        if d:
            raise ConfigError(f"[ring] {sorted(d)} with ring.model = 'rigid' (rule: the rim "
                              f"keys need ring.model = 'flexible')")
        return RingOptions()
    if gear is None:
        raise ConfigError("ring.model = 'flexible' with [lumped] (rule: the rim needs the "
                          "ring's tooth geometry from [gear])")
    h = _positive(_length(d, "rim_thickness", s, 0.0), "ring.rim_thickness", True)
    if h <= 0.0:
        raise ConfigError(f"ring.rim_thickness = {h!r} m (rule: positive radial thickness, "
                          f"rim_thickness_mm or rim_thickness)")
    el = _take(d, "elements", s, 72, kind=int)
    if el < RIM_ELEMENTS_MIN:
        raise ConfigError(f"ring.elements = {el} (rule: >= {RIM_ELEMENTS_MIN})")
    nm = _take(d, "n_modes", s, 50, kind=int)
    if not 3 <= nm <= 3 * el:
        raise ConfigError(f"ring.n_modes = {nm} (rule: 3 <= n_modes <= 3 * elements = "
                          f"{3 * el})")
    ns = _take(d, "n_supports", s, 0, kind=int)
    ks = {k: _positive(_take(d, k, s, 0.0), f"ring.{k}", True)
          for k in ("support_k_radial", "support_k_tangential", "support_k_axial",
                    "foundation_k_radial", "foundation_k_tangential", "foundation_k_axial")}
    rs = _positive(_length(d, "support_radius", s, 0.0), "ring.support_radius", True)
    zeta = _take(d, "modal_damping_ratio", s, 0.02)
    att = _take(d, "attachment", s, "zone", kind=str)
    _no_extra(d, s)
    if att not in RING_ATTACHMENTS:
        raise ConfigError(f"ring.attachment = {att!r} (rule: one of "
                          f"{', '.join(RING_ATTACHMENTS)})")
    if not 0.0 <= zeta < 1.0:
        raise ConfigError(f"ring.modal_damping_ratio = {zeta!r} (rule: 0 <= ratio < 1)")
    found = [k for k in ks if k.startswith("foundation") and ks[k] > 0.0]
    disc = [k for k in ks if k.startswith("support") and ks[k] > 0.0]
    if ns == 0:
        if disc or rs > 0.0:
            raise ConfigError(f"ring.{(disc or ['support_radius'])[0]} with ring.n_supports = 0 "
                              f"(rule: discrete-support keys need n_supports >= "
                              f"{RIM_SUPPORTS_MIN}; n_supports = 0 is the foundation)")
        for k in ("foundation_k_radial", "foundation_k_tangential", "foundation_k_axial"):
            if not ks[k] > 0.0:
                raise ConfigError(f"ring.{k} = {ks[k]!r} with ring.n_supports = 0 (rule: a "
                                  f"foundation needs positive radial, tangential and axial "
                                  f"stiffness in N/m per m)")
    else:
        if ns < RIM_SUPPORTS_MIN:
            raise ConfigError(f"ring.n_supports = {ns} (rule: 0 (foundation) or >= "
                              f"{RIM_SUPPORTS_MIN})")
        if found:
            raise ConfigError(f"ring.{found[0]} with ring.n_supports = {ns} (rule: either "
                              f"discrete supports or a foundation)")
        for k in ("support_k_radial", "support_k_tangential", "support_k_axial"):
            if not ks[k] > 0.0:
                raise ConfigError(f"ring.{k} = {ks[k]!r} (rule: positive stiffness in N/m per "
                                  f"support with n_supports = {ns})")
    return RingOptions(model=model, rim_thickness=float(h), elements=el, n_modes=nm,
                       n_supports=ns, support_radius=float(rs), modal_damping_ratio=float(zeta),
                       attachment=att, **{k: float(v) for k, v in ks.items()})


@dataclass(frozen=True)
class StageConfig:
    """A validated gear-set description (one of ``gear`` / ``lumped`` is set)."""

    name: str
    gear: GearData | None
    lumped: LumpedData | None
    material: Material
    mesh: MeshOptions
    supports: dict[str, tuple[float, ...]]  # body -> 6 stiffnesses (x y z thx thy thz)
    support_damping: dict[str, tuple[float, ...]] | None
    bodies: dict[str, BodyOverride]
    carrier_flange: Flange
    sun_flange: Flange
    damping_ratio: float
    solver: SolverOptions
    gravity: tuple[float, float, float] | None
    assumptions: tuple[str, ...] = field(default_factory=tuple)
    errors: Errors = Errors()
    source: str = ""
    damping: DampingOptions = DampingOptions()
    loads: LoadOptions = LoadOptions()
    gravity_tilt: float = 0.0  # rad, shaft tilt (already applied to ``gravity``)
    design: DesignData = field(default_factory=DesignData)  # [design]: design-check data
    ring: RingOptions = RingOptions()  # [ring]: rigid (default) or flexible rim

    @property
    def n_planets(self) -> int:
        return self.gear.n_planets if self.gear is not None else self.lumped.n_planets


def _take(d: dict, key: str, section: str, default: Any = ..., kind: type | tuple = (int, float)):
    if key not in d:
        if default is ...:
            raise ConfigError(f"[{section}] {key} is missing (rule: required)")
        return default
    v = d.pop(key)
    if kind is not None and not isinstance(v, kind) or isinstance(v, bool) and kind != bool:
        raise ConfigError(f"[{section}] {key} = {v!r} (rule: must be {kind})")
    return v


def _positive(v: float, name: str, allow_zero: bool = False) -> float:
    ok = (v >= 0.0) if allow_zero else (v > 0.0)
    if not (np.isfinite(v) and ok):
        rule = "non-negative" if allow_zero else "positive"
        raise ConfigError(f"{name} = {v!r} (rule: {rule} finite number)")
    return float(v)


def _no_extra(d: dict, section: str) -> None:
    if d:
        raise ConfigError(f"[{section}] unknown key(s) {sorted(d)} (rule: see docs/config.md)")


def _length(d: dict, key: str, section: str, default: Any = ...) -> float | None:
    """Read ``key_mm`` (mm) or ``key`` (m); returns m or the default."""
    if f"{key}_mm" in d and key in d:
        raise ConfigError(f"[{section}] both {key} and {key}_mm given (rule: one of them)")
    if f"{key}_mm" in d:
        return _take(d, f"{key}_mm", section) * MM
    return _take(d, key, section, default)


def _angle(d: dict, key: str, section: str, default: Any = ...) -> float | None:
    if f"{key}_deg" in d:
        return _take(d, f"{key}_deg", section) * DEG
    return _take(d, key, section, default)


def _hand(v: str, section: str) -> int:
    if v not in SUN_HANDS:
        raise ConfigError(f"[{section}] sun_hand = {v!r} (rule: 'right' or 'left')")
    return SUN_HANDS[v]


def _parse_gear(d: dict) -> GearData:
    s = "gear"
    d = dict(d)
    m_n = _positive(_length(d, "normal_module", s), "gear.normal_module")
    a_n = _angle(d, "normal_pressure_angle", s)
    beta = _angle(d, "helix_angle", s, 0.0)
    z = {k: _take(d, k, s, kind=int) for k in ("z_sun", "z_planet", "z_ring", "n_planets")}
    bw = _length(d, "face_width", s, None)
    b = {}
    for g in ("sun", "planet", "ring"):
        b[g] = _length(d, f"face_width_{g}", s, bw)
        if b[g] is None:
            raise ConfigError(f"[gear] face_width_{g}_mm is missing (rule: give face_width_mm "
                              f"or one per gear)")
        _positive(b[g], f"gear.face_width_{g}")
    bl = _length(d, "backlash", s, 0.0)
    angles = d.pop("planet_angles_deg", None)
    if angles is not None:
        angles = tuple(float(a) * DEG for a in angles)
    tips = {g: _length(d, f"tip_diameter_{g}", s, None) for g in ("sun", "planet", "ring")}
    gd = GearData(
        normal_module=m_n, normal_pressure_angle=a_n, helix_angle=beta,
        z_sun=z["z_sun"], z_planet=z["z_planet"], z_ring=z["z_ring"], n_planets=z["n_planets"],
        face_width_sun=b["sun"], face_width_planet=b["planet"], face_width_ring=b["ring"],
        sun_hand=_hand(_take(d, "sun_hand", s, "right", kind=str), s),
        x_sun=_take(d, "x_sun", s, None), x_planet=_take(d, "x_planet", s, 0.0),
        x_ring=_take(d, "x_ring", s, None),
        center_distance=_length(d, "center_distance", s, None),
        addendum_factor=_take(d, "addendum_factor", s, 1.0),
        dedendum_factor=_take(d, "dedendum_factor", s, 1.25),
        tip_shortening=_take(d, "tip_shortening", s, True, kind=bool),
        planet_angles=angles,
        backlash_sp=_length(d, "backlash_sp", s, bl), backlash_rp=_length(d, "backlash_rp", s, bl),
        tip_diameter_sun=tips["sun"], tip_diameter_planet=tips["planet"],
        tip_diameter_ring=tips["ring"],
    )
    _no_extra(d, s)
    return gd


def _parse_lumped(d: dict) -> LumpedData:
    s = "lumped"
    d = dict(d)
    angles = d.pop("planet_angles_deg", None)
    if angles is not None:
        angles = tuple(float(a) * DEG for a in angles)
    ld = LumpedData(
        n_planets=_take(d, "n_planets", s, kind=int),
        carrier_radius=_positive(_length(d, "carrier_radius", s), "lumped.carrier_radius"),
        base_radius_sun=_positive(_length(d, "base_radius_sun", s), "lumped.base_radius_sun"),
        base_radius_planet=_positive(_length(d, "base_radius_planet", s),
                                     "lumped.base_radius_planet"),
        base_radius_ring=_positive(_length(d, "base_radius_ring", s), "lumped.base_radius_ring"),
        pressure_angle_sp=_angle(d, "pressure_angle_sp", s),
        pressure_angle_rp=_angle(d, "pressure_angle_rp", s),
        k_sp=_positive(_take(d, "k_sp", s), "lumped.k_sp"),
        k_rp=_positive(_take(d, "k_rp", s), "lumped.k_rp"),
        base_helix_angle=_angle(d, "base_helix_angle", s, 0.0),
        sun_hand=_hand(_take(d, "sun_hand", s, "right", kind=str), s),
        planet_angles=angles,
        z_sun=_take(d, "z_sun", s, None, kind=int), z_planet=_take(d, "z_planet", s, None, kind=int),
        z_ring=_take(d, "z_ring", s, None, kind=int),
        face_width=_length(d, "face_width", s, 0.0),
    )
    _no_extra(d, s)
    if ld.n_planets < 1:
        raise ConfigError(f"lumped.n_planets = {ld.n_planets} (rule: at least 1)")
    # the base circles must be tangent to the lines of action through the pitch points, or
    # the mesh lever arms would silently contradict the given radii
    from math import cos
    a = ld.carrier_radius
    for name, lhs, rhs in (
            ("sun-planet", a * cos(ld.pressure_angle_sp), ld.base_radius_sun + ld.base_radius_planet),
            ("ring-planet", a * cos(ld.pressure_angle_rp), ld.base_radius_ring - ld.base_radius_planet)):
        if abs(lhs - rhs) > 1e-6 * a:
            raise ConfigError(
                f"[lumped] {name} geometry is not closed: carrier_radius * cos(pressure angle) = "
                f"{lhs:.6g} m but the base radii give {rhs:.6g} m (rule: a cos(alpha_sp) = "
                f"r_bs + r_bp and a cos(alpha_rp) = r_br - r_bp)")
    return ld


_FLANK_LENGTH_KEYS = ("tip_relief", "tip_relief_length", "root_relief", "root_relief_length",
                      "crowning", "end_relief", "end_relief_length")


def _parse_flank_modifications(mesh_d: dict) -> dict[str, FlankModification]:
    """``[mesh]`` micro-geometry keys ``<what>_<side>`` (m, or mm with ``_mm``) -> the
    modifications per flank side (FLANK_SIDES). ``<what>_planet`` sets both planet sides;
    ``<what>_planet_sp`` / ``<what>_planet_rp`` (the side loaded in the sun / ring mesh) take
    precedence. Consumes the keys it reads."""
    s = "mesh"
    shared = {}  # what -> value of the <what>_planet key
    for what in _FLANK_LENGTH_KEYS:
        shared[what] = _length(mesh_d, f"{what}_planet", s, None)
    shared["relief_shape"] = _take(mesh_d, "relief_shape_planet", s, None, kind=str)
    out = {}
    for side in FLANK_SIDES:
        vals = {}
        for what in _FLANK_LENGTH_KEYS + ("relief_shape",):
            key = f"{what}_{side}"
            if what == "relief_shape":
                v = _take(mesh_d, key, s, None, kind=str)
            else:
                v = _length(mesh_d, key, s, None)
            if v is None and side.startswith("planet"):
                v, key = shared[what], f"{what}_planet"
            if v is None:
                continue
            if what == "relief_shape":
                if v not in RELIEF_SHAPES:
                    raise ConfigError(f"mesh.{key} = {v!r} (rule: one of {RELIEF_SHAPES})")
            else:
                v = _positive(v, f"mesh.{key}", allow_zero=True)
            vals[what] = v
        if not vals:
            continue
        m = FlankModification(**vals)
        for a, b in (("tip_relief", "tip_relief_length"), ("root_relief", "root_relief_length"),
                     ("end_relief", "end_relief_length")):
            if getattr(m, a) > 0.0 and getattr(m, b) <= 0.0:
                raise ConfigError(f"mesh.{a}_{side} = {getattr(m, a)!r} m with {b}_{side} = "
                                  f"{getattr(m, b)!r} m (rule: a relief needs a positive length)")
        out[side] = m
    return out


def _six(v: Any, name: str) -> tuple[float, ...]:
    if not (isinstance(v, list) and len(v) == 6):
        raise ConfigError(f"{name} = {v!r} (rule: list of 6 numbers [kx ky kz kthx kthy kthz])")
    out = tuple(float(x) for x in v)
    for i, x in enumerate(out):
        _positive(x, f"{name}[{i}]", allow_zero=True)
    return out


def _parse_flange(d: dict, name: str, default_mode: str) -> Flange:
    s = f"flanges.{name}"
    d = dict(d)
    mode = _take(d, "mode", s, default_mode, kind=str)
    if mode not in FLANGE_MODES:
        raise ConfigError(f"[{s}] mode = {mode!r} (rule: one of {sorted(FLANGE_MODES)})")
    k = _positive(_take(d, "shaft_stiffness", s, 0.0 if mode == "free" else ...), f"{s}.shaft_stiffness",
                  allow_zero=(mode == "free"))
    c = _take(d, "shaft_damping", s, None)
    if c is not None:
        _positive(c, f"{s}.shaft_damping", allow_zero=True)
    j = _take(d, "external_inertia", s, 0.0)
    _positive(j, f"{s}.external_inertia", allow_zero=True)
    if mode == "torque" and j <= 0.0:
        raise ConfigError(f"[{s}] external_inertia = {j} with mode = 'torque' (rule: a "
                          f"torque-driven flange needs a positive external inertia in kg m^2)")
    _no_extra(d, s)
    return Flange(mode, k, c, j)


def parse_config(data: dict, source: str = "<dict>") -> StageConfig:
    """Validate a configuration mapping (as read from TOML) into a StageConfig."""
    data = copy.deepcopy(data)
    meta = data.pop("meta", {})
    name = meta.pop("name", Path(source).stem)
    assumptions = tuple(meta.pop("assumptions", ()))
    meta.pop("description", None)
    meta.pop("source", None)
    _no_extra(meta, "meta")
    if ("gear" in data) == ("lumped" in data):
        raise ConfigError(f"{source}: exactly one of [gear] or [lumped] is required")
    gear = _parse_gear(data.pop("gear")) if "gear" in data else None
    lumped = _parse_lumped(data.pop("lumped")) if "lumped" in data else None

    md = data.pop("material", {})
    mat = Material(
        youngs_modulus=_positive(_take(md, "youngs_modulus", "material", 2.06e11),
                                 "material.youngs_modulus"),
        poisson=_take(md, "poisson", "material", 0.3),
        density=_positive(_take(md, "density", "material", 7850.0), "material.density"))
    if not POISSON_MIN <= mat.poisson < POISSON_BELOW:
        raise ConfigError(f"material.poisson = {mat.poisson} (rule: {POISSON_MIN:g} <= nu < "
                          f"{POISSON_BELOW:g})")
    _no_extra(md, "material")

    mesh_d = data.pop("mesh", {})
    s = "mesh"
    flank_mods = _parse_flank_modifications(mesh_d)
    f_hb = {m: _length(mesh_d, f"f_Hbeta_{m}", s, 0.0) for m in ("sp", "rp")}
    for m, v in f_hb.items():
        if not (isinstance(v, (int, float)) and np.isfinite(v)):
            raise ConfigError(f"mesh.f_Hbeta_{m} = {v!r} (rule: finite length in m, either sign)")
    side = _take(mesh_d, "carrier_windup_side", s, "z-", kind=str)
    if side not in WINDUP_SIDES:
        raise ConfigError(f"mesh.carrier_windup_side = {side!r} (rule: one of "
                          f"{sorted(WINDUP_SIDES)}: the carrier plate that takes the torque)")
    mesh = MeshOptions(
        model=_take(mesh_d, "model", s, "potential_energy" if gear else "constant", kind=str),
        slices=_take(mesh_d, "slices", s, 16, kind=int),
        k_sp=_take(mesh_d, "k_sp", s, None), k_rp=_take(mesh_d, "k_rp", s, None),
        flanks=flank_mods, f_Hbeta_sp=float(f_hb["sp"]), f_Hbeta_rp=float(f_hb["rp"]),
        carrier_windup_stiffness=_positive(_take(mesh_d, "carrier_windup_stiffness", s, 0.0),
                                           "mesh.carrier_windup_stiffness", True),
        carrier_plate_spacing=_positive(_length(mesh_d, "carrier_plate_spacing", s, 0.0),
                                        "mesh.carrier_plate_spacing", True),
        carrier_windup_side=WINDUP_SIDES[side],
        root_fillet_factor=_take(mesh_d, "root_fillet_factor", s, 0.38))
    _no_extra(mesh_d, s)
    if mesh.model not in MESH_MODELS:
        raise ConfigError(f"mesh.model = {mesh.model!r} (rule: one of {', '.join(MESH_MODELS)})")
    if lumped is not None and mesh.model != "constant":
        raise ConfigError(f"mesh.model = {mesh.model!r} with [lumped] (rule: lumped models use "
                          f"'constant' mesh stiffness)")
    lo, hi = MESH_SLICES_RANGE
    if not lo <= mesh.slices <= hi:
        raise ConfigError(f"mesh.slices = {mesh.slices} (rule: {lo}..{hi})")
    for nm in ("k_sp", "k_rp"):
        v = getattr(mesh, nm)
        if v is not None:
            _positive(v, f"mesh.{nm}")
    if mesh.model == "constant" and gear is not None and (mesh.k_sp is None or mesh.k_rp is None):
        raise ConfigError("mesh.model = 'constant' needs mesh.k_sp and mesh.k_rp [N/m]")

    sup_d = data.pop("supports", {})
    sup_c = sup_d.pop("damping", None)
    supports = {}
    for b in BODY_NAMES:
        if b not in sup_d:
            raise ConfigError(f"[supports] {b} is missing (rule: 6 stiffnesses per body)")
        supports[b] = _six(sup_d.pop(b), f"supports.{b}")
    n_pl = gear.n_planets if gear is not None else lumped.n_planets
    for key in [k for k in sup_d if k.startswith("planet_")]:
        j = key[len("planet_"):]
        if not (j.isdigit() and 1 <= int(j) <= n_pl):
            raise ConfigError(f"[supports] {key} (rule: planet_<j> with j = 1..{n_pl})")
        supports[key] = _six(sup_d.pop(key), f"supports.{key}")
    _no_extra(sup_d, "supports")
    if supports["sun"][5] != 0.0 or supports["carrier"][5] != 0.0:
        raise ConfigError("supports.sun[5] / supports.carrier[5] must be 0 (rule: rotating "
                          "members have no torsional support; use the flanges)")
    support_damping = None
    if sup_c is not None:
        support_damping = {b: _six(sup_c.pop(b), f"supports.damping.{b}") for b in list(sup_c)}

    bod_d = data.pop("bodies", {})
    bodies = {}
    for b in list(bod_d):
        if b not in BODY_NAMES:
            raise ConfigError(f"[bodies] {b} (rule: one of {BODY_NAMES})")
        bd = dict(bod_d.pop(b))
        bodies[b] = BodyOverride(mass=_take(bd, "mass", f"bodies.{b}", None),
                                 j_polar=_take(bd, "j_polar", f"bodies.{b}", None),
                                 j_diam=_take(bd, "j_diam", f"bodies.{b}", None))
        for k, v in vars(bodies[b]).items():
            if v is not None:
                _positive(v, f"bodies.{b}.{k}", allow_zero=(k == "j_diam"))
        _no_extra(bd, f"bodies.{b}")
    if lumped is not None:
        for b in BODY_NAMES:
            o = bodies.get(b)
            if o is None or o.mass is None or o.j_polar is None:
                raise ConfigError(f"[bodies.{b}] mass and j_polar are required with [lumped]")

    fl = data.pop("flanges", {})
    carrier_flange = _parse_flange(fl.pop("carrier", {"mode": "speed", "shaft_stiffness": 1e9}),
                                   "carrier", "speed")
    sun_flange = _parse_flange(fl.pop("sun", {"mode": "torque", "shaft_stiffness": 1e8,
                                              "external_inertia": 1.0}), "sun", "torque")
    _no_extra(fl, "flanges")

    dmp = data.pop("damping", {})
    ratio = _take(dmp, "ratio", "damping", 0.005)
    if not DAMPING_RATIO_MIN <= ratio < DAMPING_RATIO_BELOW:
        raise ConfigError(f"damping.ratio = {ratio} (rule: {DAMPING_RATIO_MIN:g} <= ratio < "
                          f"{DAMPING_RATIO_BELOW:g})")
    damping = _parse_damping(dmp)
    _no_extra(dmp, "damping")
    # (damping.electrical acts only on a torque-driven sun flange, like sun.tau_in; with a
    # speed-driven sun the generator model that imposes the speed provides its damping)

    sol = data.pop("solver", {})
    solver = SolverOptions(h=_positive(_take(sol, "h", "solver", 1e-4), "solver.h"),
                           scheme=_take(sol, "scheme", "solver", "newmark", kind=str),
                           hht_alpha=_take(sol, "hht_alpha", "solver", 0.0),
                           max_contact_iterations=_take(sol, "max_contact_iterations", "solver",
                                                        30, kind=int),
                           input_hold=_take(sol, "input_hold", "solver", "linear", kind=str))
    _no_extra(sol, "solver")
    if solver.scheme not in SOLVER_SCHEMES:
        raise ConfigError(f"solver.scheme = {solver.scheme!r} (rule: newmark or hht)")
    if not HHT_ALPHA_MIN <= solver.hht_alpha <= HHT_ALPHA_MAX:
        raise ConfigError(f"solver.hht_alpha = {solver.hht_alpha} (rule: -1/3 <= alpha <= 0)")
    if solver.input_hold not in INPUT_HOLDS:
        raise ConfigError(f"solver.input_hold = {solver.input_hold!r} (rule: 'linear' or 'zero')")
    if solver.scheme == "newmark" and solver.hht_alpha != 0.0:
        raise ConfigError("solver.hht_alpha != 0 needs solver.scheme = 'hht'")

    grav = data.pop("gravity", {})
    g_on = _take(grav, "enabled", "gravity", False, kind=bool)
    g_raw = grav.pop("vector", [0.0, -9.81, 0.0])
    if not isinstance(g_raw, (list, tuple)):
        raise ConfigError(f"gravity.vector = {g_raw!r} (rule: list of 3 numbers in m/s^2)")
    g_vec = tuple(float(x) for x in g_raw)
    tilt = _finite(_angle(grav, "tilt", "gravity", 0.0), "gravity.tilt")
    _no_extra(grav, "gravity")
    if len(g_vec) != 3:
        raise ConfigError(f"gravity.vector = {g_vec} (rule: 3 components in m/s^2)")
    if not abs(tilt) < np.pi / 2:
        raise ConfigError(f"gravity.tilt = {tilt} rad (rule: |tilt| < pi/2)")
    if tilt != 0.0:
        g_vec = tilted_gravity(g_vec, tilt)
    ld = data.pop("loads", {})
    loads = LoadOptions(axial_position=_finite(_length(ld, "axial_position", "loads", 0.0),
                                               "loads.axial_position"))
    _no_extra(ld, "loads")

    errors = _parse_errors(data.pop("errors", {}), gear, lumped, supports)

    design = parse_design(data.pop("design", {}))
    ring = _parse_ring(data.pop("ring", {}), gear)
    if ring.model == "flexible" and damping.mesh_model == "fractional":
        # the fractional element's force reaches the ring body's structure vectors only, not
        # the rim's moving attachment (kernel.step): refused rather than half-coupled
        raise ConfigError("damping.mesh_model = 'fractional' with ring.model = 'flexible' "
                          "(rule: the fractional mesh element is available with the rigid "
                          "ring only)")
    _no_extra(data, "top level")
    return StageConfig(design=design, ring=ring, name=name, gear=gear, lumped=lumped, material=mat, mesh=mesh,
                       supports=supports, support_damping=support_damping, bodies=bodies,
                       carrier_flange=carrier_flange, sun_flange=sun_flange,
                       damping_ratio=float(ratio), solver=solver,
                       gravity=g_vec if g_on else None, assumptions=assumptions, source=source,
                       errors=errors, damping=damping, loads=loads, gravity_tilt=float(tilt))


def tilted_gravity(g_vec, tilt: float) -> tuple[float, float, float]:
    """Gravity vector [m/s^2] of a shaft tilted by ``tilt`` [rad]: ``g_vec`` (housing frame
    of the untilted shaft, y up, z along the gear axis towards the generator) rotated about the
    housing x axis by -tilt, so that a rotor end lifted by tilt gives (0, -g cos, +g sin)."""
    c, s_ = np.cos(tilt), np.sin(tilt)
    gx, gy, gz = g_vec
    return (float(gx), float(gy * c + gz * s_), float(-gy * s_ + gz * c))


def _parse_damping(dmp: dict) -> DampingOptions:
    """The element-class keys of [damping] (the fitted ``ratio`` is read by the caller)."""
    d0 = DampingOptions()
    model = _take(dmp, "model", "damping", d0.model, kind=str)
    if model not in DAMPING_MODELS:
        raise ConfigError(f"damping.model = {model!r} (rule: one of {DAMPING_MODELS})")
    vals = {}
    for k in ("mesh_ratio", "bearing_ratio", "shaft_ratio"):
        v = _take(dmp, k, "damping", getattr(d0, k))
        if not DAMPING_RATIO_MIN <= v < DAMPING_RATIO_BELOW:
            raise ConfigError(f"damping.{k} = {v} (rule: {DAMPING_RATIO_MIN:g} <= ratio < "
                              f"{DAMPING_RATIO_BELOW:g})")
        vals[k] = float(v)
    el = _positive(_take(dmp, "electrical", "damping", 0.0), "damping.electrical",
                   allow_zero=True)
    return DampingOptions(model=model, electrical=el, **vals, **_parse_mesh_damping(dmp, d0))


def _parse_mesh_damping(dmp: dict, d0: DampingOptions) -> dict:
    """The mesh element's keys of [damping] (mesh_model and the fractional element's)."""
    mm = _take(dmp, "mesh_model", "damping", d0.mesh_model, kind=str)
    if mm not in MESH_DAMPING_MODELS:
        raise ConfigError(f"damping.mesh_model = {mm!r} (rule: one of {MESH_DAMPING_MODELS})")
    alpha = _take(dmp, "mesh_alpha", "damping", d0.mesh_alpha)
    if not 0.0 < alpha < 1.0:
        raise ConfigError(f"damping.mesh_alpha = {alpha} (rule: 0 < alpha < 1, the order of "
                          f"the fractional derivative)")
    c_a = _take(dmp, "mesh_c_alpha", "damping", None)
    if c_a is not None:
        _positive(c_a, "damping.mesh_c_alpha", allow_zero=True)
    tune = _take(dmp, "mesh_tune_hz", "damping", None)
    if tune is not None:
        _positive(tune, "damping.mesh_tune_hz")
    n = _take(dmp, "fractional_states", "damping", d0.fractional_states)
    lo_n, hi_n = FRACTIONAL_STATES_RANGE
    if isinstance(n, bool) or not isinstance(n, int) or not lo_n <= n <= hi_n:
        raise ConfigError(f"damping.fractional_states = {n!r} (rule: integer {lo_n}..{hi_n})")
    band = _take(dmp, "fractional_band_hz", "damping", list(d0.fractional_band_hz), kind=list)
    if len(band) != 2 or not all(isinstance(b, (int, float)) and np.isfinite(b) for b in band) \
            or not (0.0 < band[0] and band[1] >= 10.0 * band[0]):
        raise ConfigError(f"damping.fractional_band_hz = {band!r} (rule: [f_lo, f_hi] in Hz, "
                          f"0 < f_lo, f_hi >= 10 f_lo)")
    if mm == "fractional" and c_a is None and tune is None:
        raise ConfigError("damping.mesh_model = 'fractional' without mesh_c_alpha or "
                          "mesh_tune_hz (rule: give c_alpha [N s^alpha/m], or the frequency "
                          "[Hz] at which the element gets the viscous mesh damping's loss)")
    return dict(mesh_model=mm, mesh_alpha=float(alpha),
                mesh_c_alpha=None if c_a is None else float(c_a),
                mesh_tune_hz=None if tune is None else float(tune), fractional_states=int(n),
                fractional_band_hz=(float(band[0]), float(band[1])))


def _finite(v: float, name: str) -> float:
    if not np.isfinite(v):
        raise ConfigError(f"{name} = {v!r} (rule: finite number)")
    return float(v)


def _pitch_table(d: dict, section: str, z: int | None, gear_name: str):
    """Single pitch deviations [m] of one gear: z finite values summing to 0 (a closed circle)."""
    if "pitch_mm" in d and "pitch" in d:
        raise ConfigError(f"[{section}] both pitch and pitch_mm given (rule: one of them)")
    scale = MM if "pitch_mm" in d else 1.0
    v = d.pop("pitch_mm" if "pitch_mm" in d else "pitch", None)
    if v is None:
        return None
    name = f"{section}.pitch"
    if z is None:
        raise ConfigError(f"{name} given without a tooth count of the {gear_name} (rule: "
                          f"pitch deviations need [gear] data)")
    if not (isinstance(v, list) and len(v) == z and
            all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)):
        raise ConfigError(f"{name} = {v!r} (rule: a list of {z} numbers, one single pitch "
                          f"deviation per tooth of the {gear_name}, m)")
    out = tuple(_finite(float(x) * scale, f"{name}[{i}]") for i, x in enumerate(v))
    total = sum(out)
    if abs(total) > 1e-9 + 1e-6 * max(abs(x) for x in out):
        raise ConfigError(f"{name}: sum = {total:.6g} m (rule: the single pitch deviations of a "
                          f"gear add up to 0, the teeth close the circle)")
    return out


def _parse_body_errors(d: dict, section: str, z: int | None, gear_name: str,
                       pitch: bool = True) -> BodyErrors:
    d = dict(d)
    ro = _positive(_length(d, "runout", section, 0.0), f"{section}.runout", True)
    ph = _finite(_angle(d, "runout_phase", section, 0.0), f"{section}.runout_phase")
    tab = _pitch_table(d, section, z, gear_name) if pitch else None
    _no_extra(d, section)
    return BodyErrors(ro, ph, tab)


def _parse_errors(d: dict, gear: GearData | None, lumped: LumpedData | None,
                  supports: dict) -> Errors:
    """The [errors] section: pin errors, clearances, run-outs, pitch deviations (all SI)."""
    d = dict(d)
    n = gear.n_planets if gear is not None else lumped.n_planets
    zs = gear.z_sun if gear is not None else lumped.z_sun
    zp = gear.z_planet if gear is not None else lumped.z_planet
    zr = gear.z_ring if gear is not None else lumped.z_ring
    sun = _parse_body_errors(d.pop("sun", {}), "errors.sun", zs, "sun")
    ring = _parse_body_errors(d.pop("ring", {}), "errors.ring", zr, "ring")
    carrier = _parse_body_errors(d.pop("carrier", {}), "errors.carrier", None, "carrier",
                                 pitch=False)
    planets = []
    for j in range(1, n + 1):
        s = f"errors.planet_{j}"
        pd = dict(d.pop(f"planet_{j}", {}))
        pe = PlanetErrors(
            pin_t=_finite(_length(pd, "pin_t", s, 0.0), f"{s}.pin_t"),
            pin_r=_finite(_length(pd, "pin_r", s, 0.0), f"{s}.pin_r"),
            clearance=_positive(_length(pd, "clearance", s, 0.0), f"{s}.clearance", True),
            runout=_positive(_length(pd, "runout", s, 0.0), f"{s}.runout", True),
            runout_phase=_finite(_angle(pd, "runout_phase", s, 0.0), f"{s}.runout_phase"),
            pitch=_pitch_table(pd, s, zp, "planet"))
        _no_extra(pd, s)
        if pe.clearance > 0.0:
            k = supports.get(f"planet_{j}", supports["planet"])
            if k[0] != k[1] or k[0] <= 0.0:
                raise ConfigError(f"{s}.clearance = {pe.clearance} m with planet bearing "
                                  f"stiffness kr = {k[0]}, kt = {k[1]} N/m (rule: a bearing "
                                  f"with clearance needs kr = kt > 0, an isotropic radial "
                                  f"stiffness)")
        planets.append(pe)
    for key in [k for k in d if k.startswith("planet_")]:
        raise ConfigError(f"[errors] {key} (rule: planet_<j> with j = 1..{n})")
    if lumped is not None and any(t is not None for t in
                                  [sun.pitch, ring.pitch] + [pe.pitch for pe in planets]):
        raise ConfigError("errors.*.pitch with [lumped] (rule: pitch deviations need [gear] "
                          "data)")
    pc = _take(d, "pitch_class", "errors", 0, kind=int)
    if not PITCH_CLASS_RANGE[0] <= pc <= PITCH_CLASS_RANGE[1]:
        raise ConfigError(f"errors.pitch_class = {pc} (rule: ISO 1328-1:2013 flank tolerance "
                          f"class 1..11, 0 = no generated pitch deviations)")
    if pc and gear is None:
        raise ConfigError(f"errors.pitch_class = {pc} with [lumped] (rule: the tolerances "
                          f"need [gear] data: module and diameters)")
    ps = _take(d, "pitch_seed", "errors", 0, kind=int)
    tol = _positive(_length(d, "pin_tolerance", "errors", 0.0), "errors.pin_tolerance", True)
    pin_seed = _take(d, "pin_seed", "errors", 0, kind=int)
    for nm, v in (("pitch_seed", ps), ("pin_seed", pin_seed)):
        if v < 0:
            raise ConfigError(f"errors.{nm} = {v} (rule: a non-negative integer)")
    _no_extra(d, "errors")
    return Errors(sun=sun, ring=ring, carrier=carrier, planets=tuple(planets), pitch_class=pc,
                  pitch_seed=ps, pin_tolerance=tol, pin_seed=pin_seed)


def load_config(path: str | Path) -> StageConfig:
    """Read and validate a gear-set TOML file."""
    path = Path(path)
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except FileNotFoundError:
        raise ConfigError(f"config file {path} not found") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: invalid TOML: {e}") from None
    return parse_config(data, str(path))


def with_changes(cfg: StageConfig, **changes: Any) -> StageConfig:
    """A copy of ``cfg`` with top-level fields replaced (dataclasses.replace)."""
    return replace(cfg, **changes)


# --- raw-dict helpers (FMU parameters and sweeps address config fields by path) ------------
def normalize_units(raw: dict) -> dict:
    """Copy of a raw config with every ``*_mm`` / ``*_deg`` key converted to SI (m, rad) and
    shared ``face_width``/``backlash`` expanded per gear/mesh and the planet's shared
    micro-geometry keys (``tip_relief_planet``, ...) per flank side (``_planet_sp``,
    ``_planet_rp``), so that each field has exactly one SI path (used by the FMU parameters
    and sweeps)."""
    def conv(d):
        if not isinstance(d, dict):
            return d
        out = {}
        for k, v in d.items():
            if k.endswith("_mm") and isinstance(v, (int, float)) and not isinstance(v, bool):
                out[k[:-3]] = float(v) * MM
            elif k.endswith("_mm") and isinstance(v, list):
                out[k[:-3]] = [float(x) * MM for x in v]
            elif k.endswith("_deg") and isinstance(v, (int, float)) and not isinstance(v, bool):
                out[k[:-4]] = float(v) * DEG
            elif k.endswith("_deg") and isinstance(v, list):
                out[k[:-4]] = [float(x) * DEG for x in v]
            else:
                out[k] = conv(v)
        return out
    r = conv(copy.deepcopy(raw))
    ms = r.get("mesh")
    if isinstance(ms, dict):  # <what>_planet sets both planet flank sides
        for what in _FLANK_LENGTH_KEYS + ("relief_shape",):
            k = f"{what}_planet"
            if k in ms:
                v = ms.pop(k)
                ms.setdefault(f"{k}_sp", v)
                ms.setdefault(f"{k}_rp", v)
    g = r.get("gear")
    if g is not None:
        if "face_width" in g:
            b = g.pop("face_width")
            for n in ("sun", "planet", "ring"):
                g.setdefault(f"face_width_{n}", b)
        if "backlash" in g:
            bl = g.pop("backlash")
            g.setdefault("backlash_sp", bl)
            g.setdefault("backlash_rp", bl)
    return r


def get_path(raw: dict, path: tuple, default: Any = None) -> Any:
    """Value at a path of keys / list indices, or default."""
    d = raw
    for p in path:
        try:
            d = d[p]
        except (KeyError, IndexError, TypeError):
            return default
    return d


def set_path(raw: dict, path: tuple, value: Any) -> None:
    """Set the value at a path, creating intermediate tables."""
    d = raw
    for i, p in enumerate(path[:-1]):
        if isinstance(p, int):
            d = d[p]
        else:
            # a missing list (e.g. gravity.vector set component-wise) is created as a list,
            # not as a dict with integer keys
            d = d.setdefault(p, [] if isinstance(path[i + 1], int) else {})
    last = path[-1]
    if isinstance(last, int) and isinstance(d, list) and last >= len(d):
        d.extend([None] * (last + 1 - len(d)))
    d[last] = value


def load_raw(path: str | Path) -> dict:
    """Read a TOML config file as a raw dict (not validated)."""
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise ConfigError(f"config file {path} not found") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: invalid TOML: {e}") from None
