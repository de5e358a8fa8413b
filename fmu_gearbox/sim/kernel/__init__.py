"""Compiled hot path: contact cells, contact forces and the implicit time step.

Plain-array numba functions, no Python objects. The same routines serve the statics, the
time stepping and the outputs, so there is one implementation of the contact law.
Compiled functions are cached on disk; :mod:`fmu_gearbox.sim.kernel_cache` makes that cache
survive FMUs unpacked into a fresh temporary directory (keyed by the content hash of all files
of this package: numba's cache of a function does not notice a change in a function it calls
from another file).

One communication step is one call of :func:`advance_outputs` (steps, outputs, cycle-mean
K_gamma and K_Hbeta), with the model's constant arrays packed into two buffers (see
REAL_FIELDS): the cost of a call from Python grows with the number of array arguments (~60 ns
each), which made ~110 arguments the largest fixed cost of a communication step.

The files, each importing only those before it and nothing of fmu_gearbox (the package is
copied into a cache directory and imported from there under another name):

* ``jit`` — the compile options of every function;
* ``contact`` — the contact law of a cell (SPEC §4), flank forces and tangents, their scattering;
* ``fractional`` — the fractional-order mesh element per flank (seed 002; Maxwell states);
* ``cells`` — contact cells of the flanks at a carrier angle, flank kinematics g = G^T q;
* ``frames`` — rotating-frame and body forces;
* ``linalg`` — Woodbury solves of the mesh's rank-3 updates, small factorisations, mat-vecs;
* ``outputs`` — mesh and body outputs, their assembly, the cycle-mean K_gamma and K_Hbeta;
* ``pack`` — the packed model buffers and their unpacking;
* ``step`` — the Newmark/HHT step loop ``newmark_steps`` and the entry point
  ``advance_outputs``;
* ``rim`` — the flexible ring's modal coordinates in the step (attachment, kinematics,
  Woodbury share);
* ``stress`` — tooth stresses of a state from its cells (an outputs-only pass).
"""
from .cells import (back_flanks_out_of_reach, flank_cells, flank_cells_masked,
                    flank_kinematics, flank_kinematics_masked, pitch_cells, runout_gap)
from .contact import DAMP_FADE, contact_forces, scatter_flank_forces
from .fractional import contact_forces_frac, frac_coefficients, frac_commit, frac_state_forces
from .frames import bearing_dead_zone, clearance_forces, rotating_frame_forces
from .jit import CACHE, JIT
from .linalg import _csr_matvec, _matvec, woodbury_core, woodbury_inv, woodbury_sym
from .outputs import (assemble_outputs, body_outputs, khbeta_cycle_mean, khbeta_update,
                      kgamma_cycle_mean, kgamma_update, mesh_outputs, outputs_at)
from .pack import INT_FIELDS, REAL_FIELDS, _unpack_int, _unpack_real, pack
from .rim import RIM_OUT_INT, RIM_OUT_REAL, rim_attach, rim_outputs
from .step import advance_outputs, internal_forces, newmark_steps
from .stress import stress_from_kinematics, stress_outputs

# the names the solver, the tests and the benchmarks use (the underscored ones: tests and
# benchmarks/breakdown.py time or check the pieces)
__all__ = [
    "CACHE", "DAMP_FADE", "JIT", "INT_FIELDS", "REAL_FIELDS",
    "advance_outputs", "assemble_outputs", "back_flanks_out_of_reach", "bearing_dead_zone",
    "body_outputs", "clearance_forces",
    "contact_forces", "contact_forces_frac", "flank_cells", "frac_coefficients", "frac_commit",
    "frac_state_forces", "flank_cells_masked", "flank_kinematics",
    "flank_kinematics_masked", "internal_forces", "kgamma_cycle_mean", "kgamma_update",
    "khbeta_cycle_mean", "khbeta_update",
    "mesh_outputs", "newmark_steps", "outputs_at", "pack", "pitch_cells",
    "rotating_frame_forces", "runout_gap", "scatter_flank_forces", "stress_from_kinematics",
    "stress_outputs",
    "woodbury_core", "woodbury_inv", "woodbury_sym",
    "_csr_matvec", "_matvec", "_unpack_int", "_unpack_real", "rim_attach",
    "rim_outputs", "RIM_OUT_INT", "RIM_OUT_REAL",
]
