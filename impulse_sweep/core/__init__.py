"""Jitted physics: kernels on plain float arrays and scalars (numpy and numba only)."""
