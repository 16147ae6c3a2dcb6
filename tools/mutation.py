"""Mutation testing of the core modules with mutmut's mutation engine (mutmut pinned in the ``test`` extra).

    python tools/mutation.py                          # every module below
    python tools/mutation.py costs/energy.py          # one module
    python tools/mutation.py --list                   # modules and their test subsets
    python tools/mutation.py M --state F.json         # record every verdict in F; a re-run carries on from it
    python tools/mutation.py M --jobs 2               # two sandboxes, two mutants at a time
    python tools/mutation.py M --ids 12,40            # (re)test only these mutants (numbers as printed)
    python tools/mutation.py M --changed-since REV    # only the mutants on lines added or changed since git REV
    python tools/mutation.py costs/path_price.c       # the compiled pricer's C (this script's own mutants, below)

Each module is mutated in throw-away copies of the work tree (never in
place, so the tree stays importable and other runs are unaffected) and
judged by a fast, targeted subset of the tests; the copy is imported
through PYTHONPATH ahead of the editable install.  A function name after
``::`` restricts mutation to that function or class (the controller's constraint,
the edge table), names joined by ``+`` to several.

mutmut 2.5.1 generates the mutants; this script runs them.  mutmut's own
runner deadlocked on this machine (no test process, 0% CPU, after 50-150
mutants), so each mutant's tests run here as one subprocess with a wall
time limit (its process group killed when it is reached), output to
/dev/null.  A test run that passes (pytest exit 0) lets the mutant survive,
any other exit kills it (the unmutated run must pass first), one over the
limit times out.

With ``--state``, every verdict is written there as it is reached (atomically),
so an interrupted run carries on where it stopped: killed and timed-out
mutants are kept, survivors are tested again when the test files changed.
Prints killed / survived / timed-out counts per module and the diff of every
survivor (and of every mutant that timed out); ``--json F`` writes them too.
docs/testing.md holds the latest results and why each survivor is harmless.

mutmut cannot mutate C, so a ``.c`` module's mutants are made here, line by line, outside
comments, string literals and preprocessor lines: arithmetic operators and compound
assignments (+ -, * /), comparisons (< <= >, > >= <, == !=), && ||, float constants (0.0 1.0,
1.0 2.0 0.0, 0.5 1.0, 2.0 1.0, 1e-6 1e-5), integer constants +1 and -1, the branches of ?:
swapped, and a simple statement (an assignment, ++, memcpy) made empty.  Each sandbox gets its
own MMPLAN_CACHE_DIR and the module that loads the library (``NATIVE``) builds it before the
tests run: a mutant gcc cannot build (or that does not load) is counted "not compiled", never
judged by tests that would then run the Python fallback.
"""

from __future__ import annotations

import argparse
import ast
import difflib
import hashlib
import json
import os
import queue
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from mutmut import Context, RelativeMutationID, list_mutations, mutate

ROOT = Path(__file__).resolve().parents[1]

# module (optionally ::function or ::class) -> the tests that judge its mutants (files or pytest node ids), fastest first:
# pytest stops at the first failure, so a killed mutant costs the tests up to the one that kills it
_FRICTION_TESTS = (
    "tests/test_world_friction.py",
    "tests/test_world.py::test_friction_regions_give_each_surface_its_friction",
    "tests/statespaces/test_slippery.py",
    "tests/costs/test_surfaces_mutants.py",
    "tests/costs/test_surfaces.py",
)
_WALKABLE_RULE_TESTS = (
    "tests/statespaces/test_slippery.py",
    "tests/test_validity_mutants.py",
    "tests/statespaces/test_validity.py::test_edge_rules",
    "tests/statespaces/test_validity.py::test_state_rules_name_the_reason",
    # the batch against fcl: both modes with the margin's rims, each mode alone without
    "tests/statespaces/test_validity.py::test_batch_agrees_with_fcl_on_every_candidate_edge[modes0-True]",
    "tests/statespaces/test_validity.py::test_batch_agrees_with_fcl_on_every_candidate_edge[modes1-False]",
    "tests/statespaces/test_validity.py::test_batch_agrees_with_fcl_on_every_candidate_edge[modes2-False]",
    "tests/test_body_geometry.py",
)
_PRICER_TESTS = (  # incremental prices against from-scratch ones, then refinement with them against plain pricing
    "tests/costs/test_path_pricer_incremental.py",
    "tests/costs/test_path_pricer_mutants.py",
    "tests/costs/test_energy_mutants.py::test_one_path_pricer_prices_many_related_paths_as_path_energy_does",
    "tests/test_refine.py::test_cached_pricing_refines_exactly_as_the_plain_path_energy",
)
# a flight's price and its profile, from the last flight of its shape (against the one from scratch) and
# from scratch (against the README's formula and the speed envelope's integral)
_FLIGHT_TESTS = (
    "tests/costs/test_path_pricer_incremental.py",
    "tests/costs/test_path_pricer_mutants.py",
    "tests/costs/test_energy_mutants.py",
    "tests/costs/test_energy.py",
)
MODULES: dict[str, tuple[str, ...]] = {
    "costs/energy.py": (
        "tests/costs/test_path_pricer_incremental.py",
        "tests/costs/test_path_pricer_mutants.py",
        "tests/costs/test_energy.py",
        "tests/costs/test_energy_mutants.py",
        "tests/costs/test_energy_terms.py",
        "tests/costs/test_surfaces_mutants.py",
        "tests/costs/test_surfaces.py",
        "tests/test_refine.py::test_cached_pricing_refines_exactly_as_the_plain_path_energy",
    ),
    # refinement's price memo: the same prices and headings as path_energy / segment_headings, path after path
    "costs/energy.py::PathPricer": _PRICER_TESTS,
    # the incremental pricing (70690f7, f36cdf6, 2d5bfef): the profile, the flight, the path's segments, the pricer
    "costs/energy.py::_segment_time_s+_edge+_corner_mps+_Profile+_Flight+_FlightParts+_yaw_step+_priced_flight+_Window+PathPricer+_terms+_segment": (
        _FLIGHT_TESTS
    ),
    "costs/surfaces.py": ("tests/costs/test_surfaces_mutants.py", "tests/costs/test_surfaces.py"),
    "costs/objective.py": ("tests/costs/test_objective_mutants.py",),
    "statespaces/roadmap_objective.py": ("tests/statespaces/test_edge_table.py", "tests/costs/test_objective_mutants.py"),
    "statespaces/validity.py": (*_WALKABLE_RULE_TESTS, "tests/statespaces/test_edge_table.py"),
    # the edge table PRM's callbacks read (states by (position, mode), bound by identity) and the motion validator asking it first
    "statespaces/validity.py::EdgeTable": ("tests/statespaces/test_edge_table.py", "tests/test_validity_mutants.py"),
    "statespaces/validity.py::MultiModalMotionValidator": ("tests/statespaces/test_edge_table.py", "tests/test_validity_mutants.py"),
    "mmplan/world.py": (
        "tests/test_world_friction.py",
        "tests/test_world_mutants.py",
        "tests/test_world.py",
        "tests/statespaces/test_validity.py::test_edge_rules",
        "tests/statespaces/test_validity.py::test_state_rules_name_the_reason",
    ),  # test_world_mutants.py holds a smaller twin of the batch-vs-fcl test (a seventh of its time)
    # the friction of the surfaces: the regions, the one under a point (the ROM's rule), what walking there costs
    # the broad phase of the batch edge check (a missed pair is an edge through a box), against brute force
    "mmplan/world.py::overlapping_pairs": (
        "tests/test_roadmap_build.py::test_the_broad_phase_across_several_mask_words_and_item_chunks",
        "tests/test_world_mutants.py::test_the_broad_phase_with_one_item",
        "tests/test_world_mutants.py::test_the_broad_phase_reports_positive_overlaps_once_and_nothing_else",
        "tests/test_world_mutants.py::test_the_broad_phase_with_nothing_to_pair",
        "tests/test_world_mutants.py::test_the_vectorised_sweeps_agree_with_fcl_on_candidate_edges",
    ),
    "mmplan/world.py::friction_regions": _FRICTION_TESTS,
    "mmplan/world.py::region_under": _FRICTION_TESTS,
    "mmplan/world.py::walk_regions": _FRICTION_TESTS,
    "mmplan/world.py::FrictionRegion": _FRICTION_TESTS,
    "mmplan/config_sim.py::gait_at": _FRICTION_TESTS,  # walk_regions' trot per friction
    # 23 Dec 2026 (run with --changed-since 9af8cdd): the roadmap's edge broad phase (each point's place among the
    # sorted box bounds once) and one edge's loop over a few boxes, against brute force, fcl and each other
    "mmplan/world.py::swept_boxes_collide+swept_edges_collide+_SortedBoxes+overlapping_pairs": (
        "tests/test_world.py",
        "tests/test_world_mutants.py",
        "tests/test_roadmap_build.py::test_the_broad_phase_across_several_mask_words_and_item_chunks",
    ),
    # the corner speed with the lateral bound (price and flight reference) and A*'s heuristic of every state at once
    "costs/energy.py::corner_speed_mps+_corner_mps+heuristics_J": (
        "tests/costs/test_corner_bound.py",
        "tests/costs/test_energy_mutants.py",
        "tests/costs/test_energy.py",
    ),
    # the states checked in one pass and the sampler's batched draws: the nodes of the one-at-a-time loop
    "statespaces/validity.py::states_valid": (
        "tests/statespaces/test_sampler.py",
        "tests/statespaces/test_validity.py",
        "tests/test_validity_mutants.py",
    ),
    "statespaces/sampler.py": ("tests/statespaces/test_sampler.py",),
    # a trial's flight priced from the shared one: the prices from scratch
    "costs/energy.py::_TrialFlight": _PRICER_TESTS,
    # the walkable-region rule (the feet r off unwalkable surfaces) in the state rule, the single edge and the batch
    "statespaces/validity.py::_state_problem": _WALKABLE_RULE_TESTS,
    "statespaces/validity.py::edge_rejection": _WALKABLE_RULE_TESTS,
    "statespaces/validity.py::batch_edge_validity": _WALKABLE_RULE_TESTS,
    "mmplan/refine.py": ("tests/test_refine_budget.py", "tests/test_refine_mutants.py", "tests/test_refine.py"),
    "sim/rg.py": ("tests/sim/test_rg_mutants.py", "tests/sim/test_rg.py"),
    "sim/rg.py::ReferenceGovernor": ("tests/sim/test_rg_mutants.py", "tests/sim/test_rg.py"),  # the step and its bounded restore
    # the walking controller's friction constraint: the one pyramid the controller, the RG and the checks share
    "sim/rg.py::pyramid_faces": ("tests/sim/test_control_compiled.py", "tests/sim/test_rg.py"),
    # the walking controller's RG constraint h(pose) (the pyramid of the predicted forces, compiled and numpy) and its mu
    "sim/control_walk.py::_lookahead": ("tests/sim/test_control_compiled.py", "tests/sim/test_control_walk_mutants.py"),
    "sim/control_walk.py::mu_rg_feet": ("tests/sim/test_control_compiled.py", "tests/sim/test_control_walk_mutants.py"),
    # the compiled pricer's C, judged with the compiled pricer in use (mutants made here, not by mutmut)
    "costs/path_price.c": ("tests/costs/test_compiled_price.py",),
}
# a C module -> the module whose _library() builds and loads it (None when gcc fails)
NATIVE = {"costs/path_price.c": "mmplan.costs.compiled_price"}
# the packages setuptools maps from top-level folders (pyproject: package-dir)
MAPPED = {"costs": "costs", "statespaces": "statespaces", "sim": "sim"}
KILLED, SURVIVED, TIMEOUT, NOT_COMPILED = "killed", "survived", "timeout", "not compiled"


@dataclass(frozen=True)
class CMutation:
    """One mutation of a C source line: the line as it stands and as mutated (the shape of mutmut's ids)."""

    line_number: int  # 0-based
    index: int  # among the mutations of this line
    line: str
    mutated: str


@dataclass(frozen=True)
class Mutant:
    number: int  # 1-based, in mutmut's order over the module (in source order for C)
    mid: RelativeMutationID | CMutation

    @property
    def key(self) -> str:
        """Stable while the mutated line is unchanged: its number, text and the mutation's index on it."""
        digest = hashlib.sha1(self.mid.line.encode()).hexdigest()[:10]
        return f"{self.mid.line_number + 1}:{self.mid.index}:{digest}"


def _sandbox() -> Path:
    """A copy of the work tree's files (tracked and new), importable as mmplan from PYTHONPATH."""
    files = subprocess.run(
        ["git", "ls-files", "--cached", "--others", "--exclude-standard"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.split()
    box = Path(tempfile.mkdtemp(prefix="mmplan-mutation-"))
    for name in files:
        src = ROOT / name
        if src.is_file():
            dst = box / name
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dst)
    for package, folder in MAPPED.items():
        (box / "mmplan" / package).symlink_to(Path("..") / folder)
    return box


# C tokens: what is never mutated (comments, literals, preprocessor lines) first, then numbers, names, operators
_C_TOKEN = re.compile(
    r"(?P<skip>/\*.*?\*/|//[^\n]*|\"(?:\\.|[^\"\\\n])*\"|'(?:\\.|[^'\\\n])*'|^[ \t]*#[^\n]*)"
    r"|(?P<num>(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?[fFlLuU]*)"
    r"|(?P<name>[A-Za-z_]\w*)"
    r"|(?P<op>->|\+\+|--|<<=|>>=|<<|>>|<=|>=|==|!=|&&|\|\||[-+*/%&|^]=|[-+*/%<>=!&|^~?:;,.()\[\]{}])"
    r"|(?P<space>\s+)",
    re.S | re.M,
)
_C_SWAPS = {
    "+": ("-",), "-": ("+",), "*": ("/",), "/": ("*",), "+=": ("-=",), "-=": ("+=",), "*=": ("/=",), "/=": ("*=",),
    "<": ("<=", ">"), "<=": ("<",), ">": (">=", "<"), ">=": (">",), "==": ("!=",), "!=": ("==",), "&&": ("||",), "||": ("&&",),
}
_C_FLOATS = {"0.0": ("1.0",), "1.0": ("2.0", "0.0"), "0.5": ("1.0",), "2.0": ("1.0",), "1e-6": ("1e-5",)}
_C_TYPES = {"void", "char", "short", "int", "long", "float", "double", "signed", "unsigned", "const", "static", "struct", "size_t"}
# a whole line that is one assignment, increment or memcpy: made the empty statement (';' keeps an if's or a for's body one)
_C_STATEMENT = re.compile(r"^(\s*)(?:\*?[A-Za-z_][\w\[\]+\-*>. ]*(?:[-+*/]?=(?!=)|\+\+|--)[^;]*|memcpy\(.*\));\s*(?:/\*.*\*/)?\s*$")


def _c_tokens(source: str) -> list[tuple[str, str, int]]:
    """(kind, text, offset) of every token of ``source`` that could be mutated, in order."""
    tokens, pos = [], 0
    while pos < len(source):
        t = _C_TOKEN.match(source, pos)
        if t is None:
            raise SystemExit(f"cannot tokenise the C source at offset {pos}: {source[pos:pos + 20]!r}")
        if t.lastgroup not in ("skip", "space"):
            tokens.append((t.lastgroup, t[0], pos))
        pos = t.end()
    return tokens


def _c_ternary_swap(source: str, tokens: list[tuple[str, str, int]], q: int) -> tuple[int, int, str] | None:
    """(start, end, text) swapping the branches of the ?: at tokens[q], or None when they span lines."""
    depth, nested, colon = 0, 0, None
    for j in range(q + 1, len(tokens)):
        text = tokens[j][1]
        if text in "([{":
            depth += 1
        elif text in ")]}":
            depth -= 1
        elif depth == 0 and text == "?":
            nested += 1
        elif depth == 0 and text == ":":
            if nested == 0:
                colon = j
                break
            nested -= 1
    if colon is None:
        return None
    depth, end = 0, None
    for j in range(colon + 1, len(tokens)):  # the else branch ends where the conditional expression does
        text = tokens[j][1]
        if depth == 0 and text in (")", "]", "}", ";", ","):
            end = j
            break
        depth += text in "([{"
        depth -= text in ")]}"
    if end is None:
        return None
    yes = source[tokens[q + 1][2] : tokens[colon - 1][2] + len(tokens[colon - 1][1])]
    no = source[tokens[colon + 1][2] : tokens[end - 1][2] + len(tokens[end - 1][1])]
    start, stop = tokens[q + 1][2], tokens[end - 1][2] + len(tokens[end - 1][1])
    if "\n" in source[start:stop]:
        return None
    return start, stop, f"{no} : {yes}"


def c_mutants_of(source: str) -> list[Mutant]:
    """The mutants of a C source, in source order, each confined to one line (see the module docstring)."""
    tokens = _c_tokens(source)
    types = _C_TYPES | set(re.findall(r"}\s*(\w+)\s*;", source)) | set(re.findall(r"typedef\s+[\w\s*]+?(\w+)\s*;", source))
    edits: list[tuple[int, int, str]] = []  # (start, end, replacement) offsets into source
    for q, (kind, text, pos) in enumerate(tokens):
        before = tokens[q - 1] if q else ("op", ";", 0)
        if kind == "op" and text in _C_SWAPS:
            # '*' after a type, a '(' or a statement's start is a pointer or a dereference, not a product
            if text == "*" and (before[1] in types or before[0] == "op" and before[1] not in (")", "]")):
                continue
            edits += [(pos, pos + len(text), new) for new in _C_SWAPS[text]]
        elif kind == "num" and text in _C_FLOATS:
            edits += [(pos, pos + len(text), new) for new in _C_FLOATS[text]]
        elif kind == "num" and text.isdigit():
            edits += [(pos, pos + len(text), str(int(text) + d)) for d in (1, -1) if int(text) + d >= 0]
        elif kind == "op" and text == "?":
            swap = _c_ternary_swap(source, tokens, q)
            if swap:
                edits.append(swap)
    lines = source.splitlines(keepends=True)
    starts = [0]
    for line in lines:
        starts.append(starts[-1] + len(line))
    by_line: dict[int, list[str]] = {}
    for start, end, new in sorted(edits, key=lambda e: (e[0], e[1])):
        n = next(i for i in range(len(lines)) if starts[i] <= start < starts[i + 1])
        off = start - starts[n]
        by_line.setdefault(n, []).append(lines[n][:off] + new + lines[n][off + end - start :])
    code_starts = {pos for _, _, pos in tokens}
    for n, line in enumerate(lines):
        s = _C_STATEMENT.match(line)
        if s and starts[n] + len(s[1]) in code_starts and not re.match(r"\s*(?:return\b|" + "|".join(map(re.escape, sorted(types))) + r")\b", line):
            by_line.setdefault(n, []).append(s[1] + ";\n")
    ids = [CMutation(n, i, lines[n], new) for n in sorted(by_line) for i, new in enumerate(by_line[n])]
    return [Mutant(number, mid) for number, mid in enumerate(ids, 1)]


def mutants_of(path: str, source: str, function: str = "") -> list[Mutant]:
    """Every mutant mutmut makes of ``source`` (only those inside ``function`` if given: names joined by ``+``)."""
    if path.endswith(".c"):
        if function:
            raise SystemExit(f"{path}: a C module is mutated whole (no ::{function})")
        return c_mutants_of(source)
    ids = list_mutations(Context(source=source, filename=path))
    if function:
        tree = ast.parse(source)
        nodes = [next(n for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef, ast.ClassDef)) and n.name == name) for name in function.split("+")]
        ids = [m for m in ids if any(node.lineno - 1 <= m.line_number <= node.end_lineno - 1 for node in nodes)]
    return [Mutant(number, mid) for number, mid in enumerate(ids, 1)]


def changed_lines(path: str, since: str) -> set[int]:
    """The 1-based lines of the work tree's ``path`` added or changed since the git revision ``since``."""
    diff = subprocess.run(["git", "diff", "-U0", since, "--", path], cwd=ROOT, capture_output=True, text=True)
    if diff.returncode != 0:
        raise SystemExit(f"--changed-since {since}: {diff.stderr.strip() or 'git diff failed'}")
    lines: set[int] = set()
    for hunk in re.finditer(r"^@@ -\S+ \+(\d+)(?:,(\d+))? @@", diff.stdout, re.M):
        start, count = int(hunk[1]), int(hunk[2] if hunk[2] is not None else 1)
        lines.update(range(start, start + count))
    return lines


def mutated_source(path: str, source: str, m: Mutant) -> str:
    if isinstance(m.mid, CMutation):
        lines = source.splitlines(keepends=True)
        lines[m.mid.line_number] = m.mid.mutated
        return "".join(lines)
    return mutate(Context(source=source, filename=path, mutation_id=m.mid))[0]


def diff_of(path: str, source: str, m: Mutant) -> str:
    diff = difflib.unified_diff(source.splitlines(), mutated_source(path, source, m).splitlines(), path, path, n=0, lineterm="")
    return "\n".join(list(diff)[2:])


def _tests_hash(tests: list[str]) -> str:
    h = hashlib.sha1()
    for name in [*tests, "tests/conftest.py"]:
        p = ROOT / name.partition("::")[0]
        if p.is_file():
            h.update(p.read_bytes())
    return h.hexdigest()


class _State:
    """Every verdict of one module, written through to ``path`` (if any) after each mutant."""

    def __init__(self, path: Path | None, spec: str, tests_hash: str):
        self.path, self.spec, self.tests_hash = path, spec, tests_hash
        self.verdicts: dict[str, dict] = {}
        if path and path.is_file():
            data = json.loads(path.read_text())
            if data.get("module") == spec:
                self.verdicts = data["verdicts"]
        self.lock = threading.Lock()

    def pending(self, m: Mutant) -> bool:
        v = self.verdicts.get(m.key)
        return v is None or (v["status"] == SURVIVED and v["tests_hash"] != self.tests_hash)

    def record(self, m: Mutant, status: str, seconds: float) -> None:
        with self.lock:
            self.verdicts[m.key] = {"status": status, "seconds": round(seconds, 1), "tests_hash": self.tests_hash}
            if self.path:
                tmp = self.path.with_suffix(self.path.suffix + ".tmp")
                tmp.write_text(json.dumps({"module": self.spec, "verdicts": self.verdicts}, indent=1) + "\n")
                os.replace(tmp, self.path)


_RUNNING: dict[int, subprocess.Popen] = {}  # test runs under way, by process group (killed if the script is interrupted)


def _env(box: Path, cache: Path | None) -> dict[str, str]:
    """The environment of a process in ``box``: its copy imported first; ``cache`` its own compiled-library cache
    (a C mutant's build; a shared cache would let one sandbox's build remove another's as stale)."""
    env = dict(os.environ, PYTHONPATH=str(box) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    if cache:
        env["MMPLAN_CACHE_DIR"] = str(cache)
    env.setdefault("MMPLAN_CACHE_DIR", str(Path(tempfile.gettempdir()) / "mmplan-cache-mutation"))
    return env


def _builds(box: Path, module: str, cache: Path) -> bool:
    """Whether ``module``'s ``_library()`` builds and loads the C in ``box`` (into ``cache``, where the tests find it)."""
    code = f"import sys, {module} as m; sys.exit(m._library() is None)"
    job = subprocess.run([sys.executable, "-c", code], cwd=box, env=_env(box, cache), stdin=subprocess.DEVNULL, capture_output=True, timeout=300)
    return job.returncode == 0


def _run_tests(box: Path, tests: list[str], limit_s: float | None, cache: Path | None = None) -> tuple[str, float]:
    """KILLED / SURVIVED / TIMEOUT for the tests run in ``box`` as they stand, and their wall time."""
    env = _env(box, cache)
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", "--timeout", "300", *tests]
    t = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=box, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    _RUNNING[proc.pid] = proc
    try:
        rc = proc.wait(timeout=limit_s)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        return TIMEOUT, time.perf_counter() - t
    finally:
        _RUNNING.pop(proc.pid, None)
        try:  # nothing a test started outlives its run
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    # any failure kills: tests failed (1), a collection or import error (2), conftest no longer
    # importable (4); the unmutated run passed with these very arguments, so none is a usage error
    return (SURVIVED if rc == 0 else KILLED), time.perf_counter() - t


def _drop_bytecode(file: Path) -> None:
    """A mutant can have the size and mtime second of the source it replaces: never let Python reuse a stale .pyc."""
    for pyc in (file.parent / "__pycache__").glob(f"{file.stem}.*.pyc"):
        pyc.unlink(missing_ok=True)


def run_module(
    spec: str, state_path: Path | None = None, jobs: int = 1, keep: bool = False, ids: set[int] | None = None, since: str | None = None
) -> dict:
    """Mutate ``spec`` in ``jobs`` fresh sandboxes, skipping the mutants whose verdict ``state_path`` holds
    (``ids``: test exactly these mutants, whatever their verdict; ``since``: only the mutants on lines
    changed since that git revision, numbered as among all of ``spec``'s)."""
    path, _, function = spec.partition("::")
    tests = [t for t in MODULES[spec] if (ROOT / t.partition("::")[0]).is_file()]
    if not tests:
        raise SystemExit(f"{spec}: none of its tests exist: {' '.join(MODULES[spec])}")
    source = (ROOT / path).read_text()
    mutants = mutants_of(path, source, function)
    if since:
        lines = changed_lines(path, since)
        mutants = [m for m in mutants if m.mid.line_number + 1 in lines]
    state = _State(state_path, spec, _tests_hash(tests))
    if ids and not ids <= {m.number for m in mutants}:
        raise SystemExit(f"{spec}: no mutant {min(ids - {m.number for m in mutants})} (there are {len(mutants)}{' on the changed lines' if since else ''})")
    todo = [m for m in mutants if m.number in ids] if ids else [m for m in mutants if state.pending(m)]
    boxes = [_sandbox() for _ in range(max(1, min(jobs, len(todo))))]
    scope = f" on lines changed since {since}" if since else ""
    print(f"{spec}: {len(mutants)} mutants{scope}, {len(todo)} to test, in {' '.join(map(str, boxes))}", flush=True)
    native = NATIVE.get(path)
    caches = {b: (b / ".mmplan-cache" if native else None) for b in boxes}
    t0 = time.perf_counter()
    try:
        if native and not _builds(boxes[0], native, caches[boxes[0]]):
            raise SystemExit(f"{spec}: {native} does not build the unmutated C")
        status, base_s = _run_tests(boxes[0], tests, None, caches[boxes[0]])
        if status != SURVIVED:
            raise SystemExit(f"{spec}: the tests fail on the unmutated code: {' '.join(tests)}")
        limit_s = max(60.0, 10.0 * base_s)
        work: queue.Queue[Mutant] = queue.Queue()
        for m in todo:
            work.put(m)
        done = [0]
        errors: list[BaseException] = []

        def worker(box: Path) -> None:
            try:
                _work(box)
            except BaseException as e:  # noqa: BLE001 - reported by the main thread, never lost with the thread
                errors.append(e)

        def _work(box: Path) -> None:
            target = box / path
            while not errors:
                try:
                    m = work.get_nowait()
                except queue.Empty:
                    return
                target.write_text(mutated_source(path, source, m))
                _drop_bytecode(target)
                try:
                    t = time.perf_counter()
                    if native and not _builds(box, native, caches[box]):  # else the tests would judge the Python fallback
                        status, seconds = NOT_COMPILED, time.perf_counter() - t
                    else:
                        status, seconds = _run_tests(box, tests, limit_s, caches[box])
                finally:
                    target.write_text(source)
                    _drop_bytecode(target)
                state.record(m, status, seconds)
                with state.lock:
                    done[0] += 1
                    if status != KILLED or done[0] % 20 == 0:
                        print(f"  [{done[0]}/{len(todo)}] mutant {m.number} (line {m.mid.line_number + 1}): {status} ({seconds:.0f} s)", flush=True)

        threads = [threading.Thread(target=worker, args=(b,), daemon=True) for b in boxes]
        for th in threads:
            th.start()
        while any(th.is_alive() for th in threads):  # sleep, not join: Ctrl-C gets through
            time.sleep(0.5)
        if errors:
            raise SystemExit(f"{spec}: a worker stopped ({errors[0]!r}); {work.qsize()} mutants left untested")
    finally:
        for pid, proc in list(_RUNNING.items()):
            try:
                os.killpg(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            proc.wait()  # gone before its sandbox is removed
        if not keep:
            for b in boxes:
                shutil.rmtree(b, ignore_errors=True)
    wall_s = time.perf_counter() - t0
    counts = dict.fromkeys((KILLED, SURVIVED, TIMEOUT, NOT_COMPILED, "untested"), 0)
    survivors, not_compiled = [], []
    for m in mutants:
        v = state.verdicts.get(m.key)
        status = v["status"] if v else "untested"
        counts[status] += 1
        if status == NOT_COMPILED:
            not_compiled.append(m.number)
        if status in (SURVIVED, TIMEOUT):
            survivors.append({"id": m.number, "line": m.mid.line_number + 1, "status": status, "source": m.mid.line.strip(), "diff": diff_of(path, source, m)})
    return {"module": spec, "since": since, "tests": tests, "mutants": len(mutants), "counts": counts, "survivors": survivors, "not_compiled": not_compiled, "wall_s": round(wall_s, 1), "jobs": len(boxes)}


def main(argv=None) -> int:
    # a TERM (as from kill, or a background job's only way to be stopped) cleans up like Ctrl-C
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("modules", nargs="*", help=f"default: all of {', '.join(MODULES)}")
    parser.add_argument("--list", action="store_true", help="print the modules and their test subsets")
    parser.add_argument("--json", metavar="FILE", help="write the results as JSON")
    parser.add_argument("--state", metavar="FILE", help="verdicts of one module, kept across runs (carry on after an interruption)")
    parser.add_argument("--jobs", type=int, default=1, help="mutants tested at a time, each in its own sandbox (default 1)")
    parser.add_argument("--keep", action="store_true", help="keep the sandboxes")
    parser.add_argument("--changed-since", metavar="REV", help="only the mutants on lines added or changed since this git revision")
    parser.add_argument("--ids", help="comma-separated mutant numbers to (re)test, e.g. the survivors of a run (one module)")
    args = parser.parse_args(argv)
    if args.list:
        for spec, tests in MODULES.items():
            print(f"{spec}: {' '.join(tests)}")
        return 0
    unknown = [m for m in args.modules if m not in MODULES]
    if unknown:
        parser.error(f"unknown module {unknown[0]!r} (valid: {', '.join(MODULES)})")
    if args.state and len(args.modules) != 1:
        parser.error("--state takes exactly one module")
    try:
        ids = {int(x) for x in args.ids.split(",")} if args.ids else None
    except ValueError:
        parser.error(f"--ids must be comma-separated mutant numbers, got {args.ids!r}")
    if ids and len(args.modules) != 1:
        parser.error("--ids takes exactly one module")
    if args.jobs < 1:
        parser.error(f"--jobs must be at least 1, got {args.jobs}")
    reports = []
    for spec in args.modules or list(MODULES):
        r = run_module(spec, Path(args.state) if args.state else None, jobs=args.jobs, keep=args.keep, ids=ids, since=args.changed_since)
        reports.append(r)
        c = r["counts"]
        print(
            f"{spec}: {r['mutants']} mutants{' changed since ' + r['since'] if r['since'] else ''}: {c[KILLED]} killed, {c[SURVIVED]} survived, {c[TIMEOUT]} timed out,"
            f"{f' {c[NOT_COMPILED]} not compiled,' if spec.endswith('.c') else ''}"
            f" {c['untested']} untested ({r['wall_s']:.0f} s, {r['jobs']} jobs; tests: {' '.join(r['tests'])})",
            flush=True,
        )
        if r["not_compiled"]:
            print(f"  not compiled: {' '.join(map(str, r['not_compiled']))}", flush=True)
        for s in r["survivors"]:
            print(f"  {s['status']} {s['id']} at line {s['line']}: {s['source']}\n" + "\n".join("    " + x for x in s["diff"].splitlines()), flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(reports, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
