"""Contracts of the compiled kernel's calling convention (fmu_gearbox.kernel)."""
import numpy as np

from conftest import model_from, ref_raw
from fmu_gearbox.kernel_cache import kernel
from fmu_gearbox.solver import Simulator


def test_packed_model_unpacks_to_the_arrays_that_were_packed():
    """advance_outputs receives the model as two flat buffers; the compiled unpacking must
    return every field as the array that was packed (shape and values), in the order
    REAL_FIELDS / INT_FIELDS declare; a field out of order would feed, say, the ring support
    stiffness where the planet bearing stiffness belongs."""
    sim = Simulator(model_from(ref_raw()))
    real, ints = sim._pack_sources
    for fields, src, views in (
            (kernel.REAL_FIELDS, real, kernel._unpack_real(sim._rb, sim._rl)),
            (kernel.INT_FIELDS, ints, kernel._unpack_int(sim._ib, sim._il))):
        assert len(views) == len(fields) == len(src)
        for (name, ndim), view in zip(fields, views):
            want = np.asarray(src[name])
            assert view.ndim == ndim and view.shape == want.shape, name
            assert np.array_equal(view, want.astype(view.dtype)), name
    # and the sources are the model's own arrays
    m = sim.model
    assert real["K"] is m.K and real["fl_tab_k"] is m.flanks.tab_k and ints["fl_dofs"] is m.fl_dofs
