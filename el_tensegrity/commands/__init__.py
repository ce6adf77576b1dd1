"""CLI sub-commands, one module each (see :mod:`el_tensegrity.cli`)."""
