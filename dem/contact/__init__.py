"""Contact laws composed from slots (normal, tangential, rolling), each a small njit function.

A slot is chosen by name; :data:`SLOTS` maps each slot to ``{name: function name}`` in its
module.  :func:`validate_names` answers an unknown name with the valid ones.
This package imports only numpy, numba and math.
"""
from dem.contact.normal import NORMAL_LAWS
from dem.contact.rolling import ROLLING_LAWS, ROLLING_LEVER_KINDS, ROLLING_NEEDS_HISTORY
from dem.contact.tangential import TANGENTIAL_LAWS

SLOTS = {
    "normal": ("dem.contact.normal", NORMAL_LAWS),
    "tangential": ("dem.contact.tangential", TANGENTIAL_LAWS),
    "rolling": ("dem.contact.rolling", ROLLING_LAWS),
}

__all__ = ["SLOTS", "ROLLING_LEVER_KINDS", "ROLLING_NEEDS_HISTORY"]
