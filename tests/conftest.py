"""Test-session settings, applied before any test module imports Numba."""
import os

# Several processes share the cores in the suite (worker pools, Dask workers, subprocess
# runs); OpenMP threads that spin while waiting would take the cores from each other
# (DEVELOPERS' guide, "Long runs").  The wait policy changes no result, only the waiting.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
