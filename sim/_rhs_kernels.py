"""Private numba kernels: the default sheet's Stokeslet velocity in one call.

``M(X) F(X)`` for the default :class:`sim.model.SheetModel` (elastic forces only,
free space), composed of the same kernels the general path calls one by one: the
chunked elastic forces (:mod:`sim._elastic_kernels`), the struct-of-arrays copy and
the pair-symmetric Stokeslet sum (:mod:`sim._hydro_kernels`), so both paths give
bit-identical velocities (the shear is added by the caller, in NumPy, as the
general path does: a compiled ``out += rate * y`` may fuse into one multiply-add
and round differently). One call instead of three saves the Python glue between
them (docs/performance.md, "One time step");
:class:`sim.model.SheetModel` checks the call against the parts on its first use.

Layouts: ``y``, ``f``, ``out`` ``(N, 3)`` float64; ``p``, ``fs`` ``(3, N)`` float64
(or float32 for the float32 pair terms); ``ework`` ``(C_e, N, 3)`` float64;
``swork`` ``(C_s, 3, N)`` float64 (and ``swork32`` float32); mesh arrays as in
:mod:`sim._elastic_kernels`.
"""

from __future__ import annotations

from . import _elastic_kernels as _ek
from . import _hydro_kernels as _hk
from ._numba_cache import njit

_JIT = dict(cache=True, fastmath=True, error_model="numpy")


@njit(**_JIT)
def _to_soa(y, f, p, fs):
    # (N, 3) -> (3, N), cast to the dtype of p and fs (round to nearest, as numpy's copyto)
    for i in range(y.shape[0]):
        for k in range(3):
            p[k, i] = y[i, k]
            fs[k, i] = f[i, k]


@njit(**_JIT)
def _elastic(y, triangles, ref_inv, ref_area, hinges, stretch_coeff, bend_coeff, ework, f,
             parallel):
    if parallel:
        _ek.elastic_forces_chunked_parallel(y, triangles, ref_inv, ref_area, hinges,
                                            stretch_coeff, bend_coeff, ework, f)
    else:
        _ek.elastic_forces_chunked_serial(y, triangles, ref_inv, ref_area, hinges,
                                          stretch_coeff, bend_coeff, ework, f)


@njit(**_JIT)
def sheet_rhs_f64(y, triangles, ref_inv, ref_area, hinges, stretch_coeff, bend_coeff, ework,
                  f, p, fs, eps2, swork, parallel, out):
    """Stokeslet velocities ``out`` (N, 3) of the elastic forces at ``y``; float64 pairs.

    ``parallel`` selects the threaded elastic and Stokeslet kernels (bit-identical
    to the serial ones). ``f`` receives the elastic forces.
    """
    _elastic(y, triangles, ref_inv, ref_area, hinges, stretch_coeff, bend_coeff, ework, f,
             parallel)
    _to_soa(y, f, p, fs)
    if parallel:
        _hk.stokeslet_sym_parallel(p[0], p[1], p[2], fs[0], fs[1], fs[2], eps2, swork, out)
    else:
        _hk.stokeslet_sym_serial(p[0], p[1], p[2], fs[0], fs[1], fs[2], eps2, swork, out)


@njit(**_JIT)
def sheet_rhs_f32(y, triangles, ref_inv, ref_area, hinges, stretch_coeff, bend_coeff, ework,
                  f, p, fs, eps2, swork32, swork, parallel, out):
    """As :func:`sheet_rhs_f64` with float32 pair terms (``p``, ``fs`` float32,
    ``eps2`` a float32) and float64 sums."""
    _elastic(y, triangles, ref_inv, ref_area, hinges, stretch_coeff, bend_coeff, ework, f,
             parallel)
    _to_soa(y, f, p, fs)
    if parallel:
        _hk.stokeslet_sym_f32_parallel(p[0], p[1], p[2], fs[0], fs[1], fs[2], eps2, swork32,
                                       swork, out)
    else:
        _hk.stokeslet_sym_f32_serial(p[0], p[1], p[2], fs[0], fs[1], fs[2], eps2, swork32,
                                     swork, out)
