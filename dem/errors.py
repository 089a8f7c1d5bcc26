"""Errors raised for bad input to the DEM engine."""


class DemInputError(ValueError):
    """Bad input (a value out of range, a wrong shape, an unknown name); the message names
    the argument, the offending value and the allowed range."""
