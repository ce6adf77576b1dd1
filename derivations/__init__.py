"""Re-derivations of the report's equations, each checked against the model (run ``python -m
derivations.report_equations``).  Scripts, not part of the installed package: they use only the public API
of :mod:`el_tensegrity`."""
