"""Sub-commands of the ``calibrate`` command line.

Each module here defines ``register(subparsers)``, which adds one sub-command (or a few
closely related ones) to the argparse parser and sets ``func`` on it.  ``calibrate.cli``
discovers the modules, so adding a command never touches the other commands' files.
"""
