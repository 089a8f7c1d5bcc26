"""Numba kernels over flat arrays: neighbour lists, wall geometry, contact loops, integration.

Modules here import only numpy, numba and math; they write into arrays that the caller
allocated.  The contact loops (``contact_loops.py``) are compiled once per combination of
contact-law slots (see :mod:`dem.contact_model`).
"""
