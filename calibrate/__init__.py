"""Calibration workflow: designs, analysis, optimization, verification and the command line.

``calibrate`` ties the DEM engine (:mod:`dem`) and the surrogates (:mod:`surrogates`)
together; neither of those packages imports from here.
"""
__version__ = "0.1.0"
