"""The probe process: load a compiled model library, evaluate its Functions at given inputs, print the results.

Started by :func:`el_tensegrity.codegen.probe.in_child` (this file run as a script, without importing the
package: it needs only CasADi) with a JSON request on stdin::

    {"library": path, "cases": [{"function": name, "kind": null | "jac" | "fwd" | "adj",
                                 "args": [nonzeros of each input]}, ...]}

It answers one line ``PROBE {json}`` on stdout: per case the signature (input/output names, serialized
sparsities) and the outputs (shape, column-major dense values), or an ``"error"``.  A library that crashes
kills only this process; the caller sees the signal.
"""

from __future__ import annotations

import json
import sys


def _signature(fn) -> dict:
    return {"name_in": list(fn.name_in()), "name_out": list(fn.name_out()),
            "sparsity_in": [fn.sparsity_in(i).serialize() for i in range(fn.n_in())],
            "sparsity_out": [fn.sparsity_out(i).serialize() for i in range(fn.n_out())]}


def _answer(request: dict) -> dict:
    import casadi as ca

    try:
        imp = ca.Importer(request["library"], "dll")
    except RuntimeError as exc:
        return {"error": str(exc)[-1500:]}
    loaded: dict = {}
    results = []
    for case in request["cases"]:
        name, kind = case["function"], case["kind"]
        try:
            if name not in loaded:
                loaded[name] = ca.external(name, imp)
            f = loaded[name]
            fn = {None: lambda: f, "jac": f.jacobian, "fwd": lambda: f.forward(1),
                  "adj": lambda: f.reverse(1)}[kind]()
            sig = _signature(fn)
            if fn.n_in() != len(case["args"]) or any(fn.nnz_in(i) != len(a) for i, a in enumerate(case["args"])):
                results.append({"signature": sig, "outputs": []})  # the caller reports the signature
                continue
            res = fn.call([ca.DM(fn.sparsity_in(i), a) for i, a in enumerate(case["args"])])
            results.append({"signature": sig, "outputs": [{"shape": [r.size1(), r.size2()],
                                                           "data": r.full().ravel(order="F").tolist()}
                                                          for r in res]})
        except RuntimeError as exc:
            results.append({"error": f"{str(exc)[-1000:]}"})
    return {"cases": results}


def main() -> int:
    request = json.loads(sys.stdin.read())
    answer = _answer(request)
    sys.stdout.write("PROBE " + json.dumps(answer) + "\n")
    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
