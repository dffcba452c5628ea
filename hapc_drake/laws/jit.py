"""The one decorator for per-tick laws: numba-compiled (cached on disk) so a 100 Hz tick of
every agent costs microseconds; numpy's per-call overhead on 4–8 element arrays does not."""

import numba

jit = numba.njit(cache=True, error_model="numpy", boundscheck=True)
