"""The documentation is executed and checked against the code.

* ``docs/tutorial.md``: every ``python`` block runs, in order, in one namespace (as a reader pastes them),
  and its output must match the ``text`` block printed after it — numbers to one unit of their last printed
  digit, words exactly.  Steps preceded by ``<!-- test: slow -->`` (compiling the ground model, whole jumps,
  optimisations) run only in the slow tests; the default run executes every other step.
* ``docs/cli.md`` is generated from the argument parsers and must be up to date.
* The site's structure: every page in ``docs/`` is in a table of contents, and every public module of the
  package is on a page of the API reference (``docs/api/``), so nothing new is left out of the site.
* ``docs/make_validation_figures.py --quick`` runs (the figures and numbers of ``docs/validation.md``).

The site itself is built by ``.ci/run`` (``sphinx-build -W``), which needs the ``docs`` extra.
"""

from __future__ import annotations

import contextlib
import gc
import importlib.util
import io
import json
import math
import pkgutil
import re
from dataclasses import dataclass
from pathlib import Path

import pytest

import el_tensegrity

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
MAX_STEP_LINES = 10
MAX_LINE_WIDTH = 88   # what the site shows without a horizontal scroll bar


# ---------------------------------------------------------------------------------------------- tutorial
@dataclass
class Step:
    code: str
    output: str | None
    slow: bool
    line: int

    @property
    def n_lines(self) -> int:
        return sum(1 for ln in self.code.splitlines() if ln.strip())


_FENCE = re.compile(r"^```(\w*)\s*$")


def tutorial_steps(text: str) -> list[Step]:
    """The ``python`` blocks of a Markdown page, each with the ``text`` block that follows it (if any) and
    whether a ``<!-- test: slow -->`` comment precedes it."""
    lines = text.splitlines()
    blocks = []  # (language, body, first line number, slow marker)
    i = 0
    while i < len(lines):
        m = _FENCE.match(lines[i])
        if m and m.group(1):
            j = i + 1
            while not lines[j].startswith("```"):
                j += 1
            prev = [ln for ln in lines[:i] if ln.strip()]
            slow = bool(prev) and prev[-1].strip() == "<!-- test: slow -->"
            gap = [ln for ln in lines[blocks[-1][4] + 1:i] if ln.strip()] if blocks else None
            blocks.append((m.group(1), "\n".join(lines[i + 1:j]), i + 1, slow, j, gap))
            i = j + 1
        else:
            i += 1
    steps = []
    for k, (lang, body, line, slow, _end, _gap) in enumerate(blocks):
        if lang != "python":
            continue
        out = None
        if k + 1 < len(blocks) and blocks[k + 1][0] == "text" and not blocks[k + 1][5]:
            out = blocks[k + 1][1]
        steps.append(Step(body, out, slow, line))
    return steps


_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def _last_digit(token: str) -> float:
    """One unit of the last printed digit of a number as printed (``23.1`` → 0.1, ``4e-07`` → 1e-07)."""
    mant, _, exp = token.lower().partition("e")
    dec = len(mant.split(".")[1]) if "." in mant else 0
    return 10.0 ** (-dec + (int(exp) if exp else 0))


def same_output(got: str, want: str) -> str | None:
    """None when ``got`` matches ``want`` (numbers within one unit of their last printed digit, everything
    else exactly up to whitespace), else a description of the first difference."""
    g_lines = [ln.split() for ln in got.strip().splitlines()]
    w_lines = [ln.split() for ln in want.strip().splitlines()]
    if len(g_lines) != len(w_lines):
        return f"{len(g_lines)} lines printed, {len(w_lines)} documented"
    for gl, wl in zip(g_lines, w_lines):
        g, w = " ".join(gl), " ".join(wl)
        gn, wn = _NUMBER.findall(g), _NUMBER.findall(w)
        if _NUMBER.sub("#", g) != _NUMBER.sub("#", w) or len(gn) != len(wn):
            return f"printed {g!r}, documented {w!r}"
        for a, b in zip(gn, wn):
            if not math.isclose(float(a), float(b), rel_tol=0, abs_tol=1.0001 * _last_digit(b)):
                return f"printed {a} where the page says {b} (in {w!r})"
    return None


def run_steps(steps: list[Step], where: Path, monkeypatch) -> None:
    monkeypatch.chdir(where)
    namespace: dict = {"__name__": "__tutorial__"}
    for step in steps:
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            exec(compile(step.code, f"docs/tutorial.md:{step.line}", "exec"), namespace)  # noqa: S102
        if step.output is not None:
            diff = same_output(buf.getvalue(), step.output)
            assert diff is None, f"docs/tutorial.md line {step.line}: {diff}\nprinted:\n{buf.getvalue()}"


TUTORIAL = DOCS / "tutorial.md"


@pytest.fixture(autouse=True)
def _collect_garbage():
    """The executed pages build models; collect them here, so later tests that count the models alive in
    the simulation layer's weak cache see only their own."""
    yield
    gc.collect()


def test_tutorial_steps_are_short_and_checked():
    steps = tutorial_steps(TUTORIAL.read_text())
    assert len(steps) >= 5
    for s in steps:
        assert s.n_lines <= MAX_STEP_LINES, f"docs/tutorial.md line {s.line}: {s.n_lines} lines > {MAX_STEP_LINES}"
        assert s.output is not None, f"docs/tutorial.md line {s.line}: a step without its printed output"
        wide = [ln for ln in s.code.splitlines() if len(ln) > MAX_LINE_WIDTH]
        assert not wide, f"docs/tutorial.md line {s.line}: lines wider than {MAX_LINE_WIDTH}: {wide}"
    assert any(not s.slow for s in steps) and any(s.slow for s in steps)


def test_tutorial_fast_steps_run_and_print_what_the_page_says(tmp_path, monkeypatch):
    run_steps([s for s in tutorial_steps(TUTORIAL.read_text()) if not s.slow], tmp_path, monkeypatch)


@pytest.mark.slow
def test_tutorial_all_steps_run_and_print_what_the_page_says(tmp_path, monkeypatch):
    run_steps(tutorial_steps(TUTORIAL.read_text()), tmp_path, monkeypatch)


def test_output_comparison_is_strict_where_it_should_be():
    assert same_output("apex 23.1 cm\n", "apex 23.1 cm") is None
    assert same_output("apex 23.2 cm", "apex 23.1 cm") is None          # one unit of the last digit
    assert same_output("apex 23.3 cm", "apex 23.1 cm") is not None
    assert same_output("residual 3e-07", "residual 4e-07") is None
    assert same_output("residual 6e-07", "residual 4e-07") is not None
    assert same_output("apex 23.1 m", "apex 23.1 cm") is not None       # words exactly
    assert same_output("a\nb", "a") is not None


def test_step_parser_pairs_code_with_output_and_markers():
    page = "\n".join(["text", "```python", "print(1)", "```", "", "```text", "1", "```",
                      "<!-- test: slow -->", "```python", "x = 2", "```", "words", "```text", "2", "```"])
    a, b = tutorial_steps(page)
    assert (a.code, a.output, a.slow) == ("print(1)", "1", False)
    assert (b.code, b.output, b.slow) == ("x = 2", None, True)     # prose between: not its output


@pytest.mark.slow
def test_landing_page_quick_path_runs(tmp_path, monkeypatch):
    steps = tutorial_steps((DOCS / "index.md").read_text())
    assert steps
    run_steps(steps, tmp_path, monkeypatch)


# ---------------------------------------------------------------------------------------------- validation
def test_validation_figures_quick_mode_runs_and_shows_what_the_page_claims(tmp_path):
    """The script behind docs/validation.md, on short runs: every quick check writes its figure and
    numbers, and the numbers satisfy the bounds the page and the tests state."""
    mod = _load("make_validation_figures")
    assert mod.main(["--quick", "--out", str(tmp_path)]) == 0
    res = json.loads((tmp_path / "validation_results.json").read_text())
    assert set(res) == set(mod.QUICK)
    for name, r in res.items():
        if "figure" in r:
            assert (tmp_path / r["figure"]).stat().st_size > 10_000, name
    assert max(r["drift_rel_max"] for r in res["energy"]["rows"].values()) < 1e-8
    assert res["energy"]["rows"]["jointed"]["constraint_max_m"] < 1e-9
    assert res["power"]["rows"]["1e-06"]["relative"] < 1e-4
    assert res["momentum"]["rows"]["dP_max"] < 1e-8 and res["momentum"]["rows"]["dL_max"] < 1e-8
    assert all(abs(r["rel_error"]) < 1e-4 for r in res["pendulum"]["rows"].values())
    assert all(abs(r["simulated"] - r["analytic"]) <= 2e-3 * max(abs(r["analytic"]), 1e-12)
               for r in res["flight"]["rows"].values() if r["analytic"])
    assert all(r["max_abs_diff_m_s2"] <= 1e-9 * r["max_acc_m_s2"] for r in res["oracle"]["rows"].values())
    assert all(r["grad_rel"] < 1e-6 and r["jac_rel"] < 1e-5 for r in res["derivatives"]["rows"].values())


def test_validation_page_has_a_generated_block_for_every_check():
    mod = _load("make_validation_figures")
    text = (DOCS / "validation.md").read_text()
    blocks = dict(re.findall(r"<!-- BEGIN validation:(\w+) -->\n(.*?)<!-- END validation:\1 -->", text, re.S))
    assert set(blocks) == set(mod.CHECKS)
    empty = sorted(n for n, b in blocks.items() if not b.strip())
    assert not empty, f"run python docs/make_validation_figures.py --only {','.join(empty)}"
    for name in blocks:
        if f"figures/validation_{name}.png" in text:
            assert (DOCS / "figures" / f"validation_{name}.png").exists(), name


def test_every_test_the_validation_page_cites_exists():
    text = (DOCS / "validation.md").read_text()
    cited = set(re.findall(r"\b(test_[a-z0-9_]+)\b(?!\.py)", text))
    defined = set()
    for f in (ROOT / "tests").glob("test_*.py"):
        defined |= set(re.findall(r"^def (test_\w+)", f.read_text(), re.M))
    assert cited and not sorted(cited - defined), sorted(cited - defined)


# ---------------------------------------------------------------------------------------------- CLI page
def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, DOCS / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_cli_reference_is_up_to_date():
    """docs/cli.md is generated from the parsers; regenerate it when an option changes."""
    mod = _load("make_cli_reference")
    assert (DOCS / "cli.md").read_text() == mod.render(), \
        "docs/cli.md is stale: run python docs/make_cli_reference.py"


def test_cli_reference_lists_every_option_with_its_default():
    from el_tensegrity.cli import build_parser

    text = (DOCS / "cli.md").read_text()
    mod = _load("make_cli_reference")
    subs = mod._subcommands(build_parser())
    assert subs
    for name, sp in subs.items():
        section = text.split(f"## el-tensegrity {name}\n", 1)[1].split("\n## ", 1)[0]
        for action in mod._options(sp):
            flag = action.option_strings[-1] if action.option_strings else action.dest
            rows = [ln for ln in section.splitlines() if ln.startswith("| `")]
            row = next((ln for ln in rows if f"`{flag}`" in ln.split(" | ")[0]), None)
            assert row is not None, f"{name}: {flag} missing from docs/cli.md"
            if isinstance(action.default, (int, float)) and not isinstance(action.default, bool) \
                    and not action.required:
                assert f"`{action.default:g}`" in row, f"{name}: default of {flag} missing"


# ---------------------------------------------------------------------------------------------- the site
def _toctree_entries(page: Path) -> set[str]:
    entries, inside = set(), False
    for ln in page.read_text().splitlines():
        if ln.startswith("```{toctree}"):
            inside = True
        elif inside and ln.startswith("```"):
            inside = False
        elif inside and ln.strip() and not ln.startswith(":"):
            entries.add(ln.strip())
    return entries


def test_every_page_is_in_the_site():
    """A Markdown page in docs/ that no table of contents lists would fail the docs build (-W)."""
    listed = set()
    for page in DOCS.glob("*.md"):
        listed |= _toctree_entries(page)
    pages = {p.stem for p in DOCS.glob("*.md")} - {"index"}
    missing = sorted(pages - listed)
    assert not missing, f"add {missing} to a toctree (docs/index.md)"


def _public_modules() -> set[str]:
    from el_tensegrity._deprecated import MOVED

    out = set()
    for info in pkgutil.walk_packages(el_tensegrity.__path__, "el_tensegrity."):
        parts = info.name.split(".")
        if any(p.startswith("_") for p in parts) or info.name in MOVED:
            continue
        if parts[1] == "cli" and len(parts) > 2:
            continue   # the sub-commands are documented by docs/cli.md
        out.add(info.name)
    return out


def test_every_public_module_is_in_the_api_reference():
    """Each layer (and module beside them) has its page; ``layer-modules`` (docs/conf.py) puts every public
    submodule of a package on it."""
    documented, whole = set(), set()
    for page in (DOCS / "api").glob("*.rst"):
        text = page.read_text()
        documented |= set(re.findall(r"^\.\. automodule:: (\S+)", text, re.M))
        whole |= set(re.findall(r"^\.\. layer-modules:: (\S+)", text, re.M))
    missing = sorted(m for m in _public_modules() - documented if m.rsplit(".", 1)[0] not in whole)
    assert not missing, f"add {missing} to a page of docs/api/ (a new layer: a page like docs/api/sim.rst)"
