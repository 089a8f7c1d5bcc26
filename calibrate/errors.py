"""Errors a user can fix: bad files, keys, columns or values.

The command line prints these as one line and exits with status 2.  The message must say
where the problem is (file, key path or column) and what is allowed.
"""


class UserError(ValueError):
    """Bad input that the user can correct; the message names the place and the allowed range."""
