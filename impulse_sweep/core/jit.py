"""The one jit policy of the package: every kernel is compiled the same way."""

import numba

# cache=True: compile once per machine, reuse across processes and runs.
# error_model="numpy": float division by zero gives inf/nan (caught as divergence), no raise.
jit = numba.njit(cache=True, nogil=True, error_model="numpy")
