"""The Reynolds solver: numba kernels (kernels.py) and the multigrid driver (multigrid.py)."""
