"""Numba kernels over flat arrays: neighbour lists, wall geometry, contact loops, integration.

Modules here import only numpy, numba and math (``prefetch.py`` also llvmlite, Numba's code
generator, for the one intrinsic Numba lacks); they write into arrays that the caller
allocated.  The contact loops (``contact_loops.py``) are compiled once per combination of
contact-law slots (see :mod:`dem.contact_model`); what does not depend on the laws (the
integration of free particles in ``integrate.py``, the wall kinematics in ``walls.py``, the
threads' work partition in ``neighbours.py``, the wall geometry's ``closest_point_called``)
lives in the shared modules, compiled once for all of them.
"""
