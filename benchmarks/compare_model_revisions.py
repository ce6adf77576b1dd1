"""Compare every named model Function of this tree with those of another git revision, value by value.

    python benchmarks/compare_model_revisions.py [--base main] [--states 6]

The base revision's ``el_tensegrity`` package is exported with ``git archive`` into a temporary directory
and run in a subprocess (``--dump``): it builds each model configuration below, draws random states (rest
shape + noise, some nodes below the ground, states off the constraint manifold, a leg's joint pressed
against another leg's half-bar so that member contact is active, random torques, per-member parameter
scatter) and evaluates every Function it has.  This tree then evaluates its Functions of the same names on
the same inputs.  Prints one JSON line per configuration (largest relative difference over every Function
and output, ``|new − old| / max(|old|_∞, 1e-300)`` per output, and whether the serialized expression graphs
are identical) and a final summary line.  Functions present only in this tree are listed as ``new``.

This is a refactoring check, not a benchmark: a structural change of the model must leave every value
unchanged to rounding (≲ 1e-12 relative).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

#: (label, topology factory name, keyword arguments of the factory, fidelity, build_model options)
CONFIGS = [
    ("robot-jointed", "icosahedron", {}, "jointed", {}),
    ("robot-jointed-ground", "icosahedron", {}, "jointed", {"ground": True}),
    ("robot-jointed-smooth", "icosahedron", {}, "jointed", {"cable_law": "smooth"}),
    ("robot-jointed-ground-smooth", "icosahedron", {}, "jointed", {"ground": True, "cable_law": "smooth"}),
    ("robot-lumped", "icosahedron", {}, "lumped", {}),
    ("robot-lumped-ground", "icosahedron", {}, "lumped", {"ground": True}),
    ("robot-lumped-ground-smooth", "icosahedron", {}, "lumped", {"ground": True, "cable_law": "smooth"}),
    ("prism-bars", "prism", {}, "jointed", {"ground": True}),
    ("prism-legs", "prism", {"legs": True}, "jointed", {"ground": True}),
    ("prism-legs-lumped", "prism", {"legs": True}, "lumped", {"ground": True}),
    ("single-leg", "single_leg", {}, "jointed", {}),
]


def _model(cfg):
    import el_tensegrity.topology as T
    from el_tensegrity.model import build_model

    _, factory, kw, fidelity, opts = cfg
    return build_model(getattr(T, factory)(**kw), fidelity, **opts)


def _states(model, n, seed):
    """Inputs (q, v, u, p) of ``n`` random states of ``model`` (see the module docstring)."""
    import el_tensegrity as et

    rng = np.random.default_rng(seed)
    params = et.preset("optimal").replace(cable_rest_length_m=None if model.topology.n_legs == 6 else 0.1)
    out = []
    for k in range(n):
        lay = model.layout
        p0 = model.parameters(params)
        vals = lay.unpack(p0)
        for name in ("cable_rest_length", "cable_stiffness", "joint_stiffness", "attached_mass"):
            if vals[name].size:
                vals[name] = vals[name] * rng.uniform(0.9, 1.1, vals[name].size)
        p = lay.pack(vals)
        q = model.reference_configuration(p).reshape(-1, 3)
        q[:, 2] -= q[:, 2].min()  # lowest node on the ground
        q = q + rng.normal(scale=3e-3, size=q.shape)
        if k % 2 == 1:
            q[:, 2] -= 2e-3  # nodes below the ground: contact forces and friction active
        t = model.topology
        press = k % 3 == 2 and (t.n_legs >= 2 or t.n_bars >= 2)
        if press:
            # press a node of member 1 (a leg's joint, or an end node) against the middle of member 2 (a
            # leg's first half-bar, or a bar), 6 mm from its axis: member contact active
            if t.n_legs >= 2:
                a = q[t.legs[1][0]]
                b = np.asarray(model.functions["joint_positions"](q.ravel(), p).full())[1]
                node = model.n_end if model.fidelity == "jointed" else t.legs[0][0]
            else:
                a, b = q[t.bars[1][0]], q[t.bars[1][1]]
                node = t.bars[0][0]
            axis = (b - a) / np.linalg.norm(b - a)
            off = np.cross(axis, [0.3, 0.5, 0.8])
            q[node] = 0.5 * (a + b) + 0.006 * off / np.linalg.norm(off)
        v = rng.normal(scale=0.5, size=model.nq)
        if k % 2 == 0 and not press:
            q, v = model.project(q.ravel(), v, p)
            q = q + rng.normal(scale=1e-5, size=q.size)  # slightly off the manifold: Baumgarte terms active
        u = rng.uniform(-20, 20, model.nu)
        out.append({"q": np.ravel(q), "v": v, "u": u, "p": p, "x": np.r_[np.ravel(q), v]})
    return out


def _evaluate(fn, state):
    args = [state[n] for n in fn.name_in()]
    return [np.asarray(o.full() if hasattr(o, "full") else o, float) for o in fn.call(args)]


def dump(path, n_states):
    import el_tensegrity

    data = {"package": str(Path(el_tensegrity.__file__).parent)}
    for ci, cfg in enumerate(CONFIGS):
        m = _model(cfg)
        states = _states(m, n_states, seed=100 + ci)
        entry = {"states": [{k: v.tolist() for k, v in s.items()} for s in states], "functions": {}}
        for name, fn in m.functions.items():
            entry["functions"][name] = {
                "serial": hashlib.sha256(fn.serialize().encode()).hexdigest(),
                "outputs": [[o.tolist() for o in _evaluate(fn, s)] for s in states],
                "name_in": fn.name_in(), "name_out": fn.name_out(),
            }
        data[cfg[0]] = entry
    Path(path).write_text(json.dumps(data))


def compare(base: str, n_states: int) -> int:
    with tempfile.TemporaryDirectory() as tmp:
        archive = Path(tmp) / "base.tar"
        subprocess.run(["git", "-C", str(ROOT), "archive", "-o", str(archive), base, "el_tensegrity"], check=True)
        with tarfile.open(archive) as tf:
            tf.extractall(Path(tmp) / "base", **({"filter": "data"} if hasattr(tarfile, "data_filter") else {}))
        out = Path(tmp) / "dump.json"
        env = dict(os.environ, PYTHONPATH=str(Path(tmp) / "base"))
        subprocess.run([sys.executable, __file__, "--dump", str(out), "--states", str(n_states)], check=True,
                       env=env, cwd=tmp)
        old = json.loads(out.read_text())
    if not old["package"].startswith(tmp):
        raise RuntimeError(f"the base run imported {old['package']}, not the exported revision")
    worst = 0.0
    for cfg in CONFIGS:
        label = cfg[0]
        m = _model(cfg)
        ref = old[label]
        states = [{k: np.asarray(v, float) for k, v in s.items()} for s in ref["states"]]
        max_rel, where, identical, changed = 0.0, None, [], []
        for name, rec in ref["functions"].items():
            fn = m.functions[name]
            if fn.name_in() != rec["name_in"] or fn.name_out() != rec["name_out"]:
                raise AssertionError(f"{label}: {name} signature changed: {rec['name_in']} → {rec['name_out']} "
                                     f"vs {fn.name_in()} → {fn.name_out()}")
            same = hashlib.sha256(fn.serialize().encode()).hexdigest() == rec["serial"]
            (identical if same else changed).append(name)
            for s, outs in zip(states, rec["outputs"]):
                for k, (new, o) in enumerate(zip(_evaluate(fn, s), outs)):
                    o = np.asarray(o, float).reshape(new.shape)
                    scale = max(np.max(np.abs(o), initial=0.0), 1e-300)
                    rel = float(np.max(np.abs(new - o), initial=0.0) / scale)
                    if rel > max_rel:
                        max_rel, where = rel, f"{name}.{fn.name_out(k)}"
        worst = max(worst, max_rel)
        print(json.dumps({"config": label, "max_rel_diff": max_rel, "at": where, "graph_identical": identical,
                          "graph_changed": changed, "new": sorted(set(m.functions) - set(ref["functions"]))}))
    print(json.dumps({"summary": "max relative difference over every configuration, Function, output and state",
                      "base": base, "states": n_states, "max_rel_diff": worst}))
    return 0 if worst < 1e-12 else 1


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default="main", help="git revision to compare with (default: main)")
    ap.add_argument("--states", type=int, default=6, help="random states per configuration (default: 6)")
    ap.add_argument("--dump", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.dump:
        dump(a.dump, a.states)
        return 0
    return compare(a.base, a.states)


if __name__ == "__main__":
    sys.exit(main())
