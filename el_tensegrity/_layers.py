"""The package's layers, in import order: a module may import only modules of its own or a lower rank.

This table is the single definition used by ``tests/test_layers.py`` (which checks every import) and by
``docs/make_architecture_figure.py`` (the package-tree figure of ``docs/architecture.md``).
"""

from __future__ import annotations

__all__ = ["LAYERS", "RANK"]

#: (name, rank, what it owns) — subpackages and top-level modules of ``el_tensegrity``
LAYERS: tuple[tuple[str, int, str], ...] = (
    ("io", 0, "atomic files, JSON"),
    ("progress", 0, "the one progress display (tqdm)"),
    ("_deprecated", 0, "old module paths"),
    ("_layers", 0, "this table"),
    ("topology", 1, "nodes, legs, bars, cables, faces, jumping angle"),
    ("params", 2, "validated Params (SI), presets, TOML, runtime vector layout"),
    ("model", 3, "Lagrangian terms, constraints, named CasADi Functions"),
    ("numpy_reference", 3, "independent NumPy oracle of the model"),
    ("fixtures", 3, "canonical small systems and states"),
    ("codegen", 4, "C code generation, content-hash cache"),
    ("control", 5, "torque profiles, controllers"),
    ("sim", 6, "integrators, events, simulate, power balance"),
    ("statics", 7, "form finding, certificate, status"),
    ("scenarios", 8, "rest, drop, standard/release jumps"),
    ("studies", 9, "sweeps, sensitivities, executors"),
    ("ocp", 10, "torque-profile optimal control"),
    ("codesign", 11, "robot design and jump protocol optimised together"),
    ("plotting", 12, "matplotlib figures"),
    ("animation", 12, "animations and still frames of a jump"),
    ("plotting_runs", 12, "figures of multi-jump runs, Monte-Carlo studies, dynamic sweeps"),
    ("cli", 13, "el-tensegrity command line"),
)

RANK: dict[str, int] = {name: rank for name, rank, _ in LAYERS}
