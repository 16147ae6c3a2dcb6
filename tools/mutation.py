"""Mutation testing of the core modules with mutmut (pinned in the ``test`` extra).

    python tools/mutation.py                      # every module below
    python tools/mutation.py costs/energy.py      # one module
    python tools/mutation.py --list               # modules and their test subsets
    python tools/mutation.py M --resume DIR       # carry on in a kept sandbox (--keep)

Each module is mutated in a throw-away copy of the work tree (never in
place, so the tree stays importable and other runs are unaffected) and
judged by a fast, targeted subset of the tests; the copy is imported
through PYTHONPATH ahead of the editable install.  A function name after
``::`` restricts mutation to that function (the walking controller's RG
constraint).  Prints killed / survived / timed-out counts per module and
the diff of every survivor (and of every mutant that timed out); ``--json F`` writes them too.
docs/testing.md holds the latest results and why each survivor is harmless.
"""

from __future__ import annotations

import argparse
import ast
import json
import os
import shutil
import sqlite3
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# module (optionally ::function) -> the tests that judge its mutants
MODULES: dict[str, tuple[str, ...]] = {
    "costs/energy.py": ("tests/costs/test_energy.py", "tests/costs/test_energy_mutants.py"),
    "costs/objective.py": ("tests/costs/test_objective_mutants.py",),
    "statespaces/validity.py": ("tests/statespaces/test_validity.py", "tests/test_body_geometry.py", "tests/test_validity_mutants.py"),
    "mmplan/world.py": ("tests/test_world.py", "tests/statespaces/test_validity.py", "tests/test_world_mutants.py"),
    "mmplan/refine.py": ("tests/test_refine.py",),
    "sim/rg.py": ("tests/sim/test_rg.py",),
    # the walking controller's friction constraint: the one pyramid the controller, the RG and the checks share
    "sim/rg.py::pyramid_faces": ("tests/sim/test_control_compiled.py", "tests/sim/test_rg.py"),
}
# the packages setuptools maps from top-level folders (pyproject: package-dir)
MAPPED = {"costs": "costs", "statespaces": "statespaces", "sim": "sim"}
STATUSES = ("ok_killed", "bad_survived", "bad_timeout", "ok_suspicious", "skipped", "untested")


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


def _function_patch(box: Path, path: str, function: str) -> Path:
    """A patch that 'adds' the lines of ``function``: mutmut --use-patch-file then mutates only those."""
    source = (box / path).read_text()
    node = next(n for n in ast.walk(ast.parse(source)) if isinstance(n, ast.FunctionDef) and n.name == function)
    lines = source.splitlines()[node.lineno - 1 : node.end_lineno]
    hunk = [f"--- {path}", f"+++ {path}", f"@@ -{node.lineno - 1},0 +{node.lineno},{len(lines)} @@", *("+" + line for line in lines)]
    patch = box / f"{function}.patch"
    patch.write_text("\n".join(hunk) + "\n")
    return patch


def _results(box: Path) -> tuple[dict[str, int], list[dict]]:
    con = sqlite3.connect(box / ".mutmut-cache")
    counts = dict.fromkeys(STATUSES, 0)
    for status, n in con.execute("select status, count(*) from Mutant group by status"):
        counts[status] = n
    survivors = []
    for mid, line_no, line in con.execute(
        "select m.id, l.line_number, l.line from Mutant m join Line l on m.line = l.id where m.status in ('bad_survived', 'bad_timeout') order by m.id"
    ):
        diff = subprocess.run([sys.executable, "-m", "mutmut", "show", str(mid)], cwd=box, capture_output=True, text=True).stdout
        survivors.append({"id": mid, "line": line_no + 1, "source": line.strip(), "diff": diff.strip()})
    return counts, survivors


def run_module(spec: str, resume: Path | None = None, keep: bool = False) -> dict:
    """Mutate ``spec`` in a fresh sandbox, or carry on in ``resume`` (mutmut skips the mutants its cache holds)."""
    path, _, function = spec.partition("::")
    tests = MODULES[spec]
    box = resume or _sandbox()
    try:
        env = dict(os.environ, PYTHONPATH=str(box) + os.pathsep + os.environ.get("PYTHONPATH", ""))
        env.setdefault("MMPLAN_CACHE_DIR", str(Path(tempfile.gettempdir()) / "mmplan-cache-mutation"))
        present = [t for t in tests if (box / t).is_file()]
        if not present:
            raise SystemExit(f"{spec}: none of its tests exist: {' '.join(tests)}")
        runner = f"{sys.executable} -m pytest -x -q -p no:cacheprovider --timeout 300 {' '.join(present)}"
        args = [sys.executable, "-m", "mutmut", "run", "--paths-to-mutate", path, "--tests-dir", "tests", "--runner", runner, "--no-progress"]
        if function:
            args += ["--use-patch-file", str(_function_patch(box, path, function))]
        print(f"{spec}: mutating in {box}", flush=True)
        t = time.perf_counter()
        proc = subprocess.run(args, cwd=box, env=env, capture_output=True, text=True)
        wall_s = time.perf_counter() - t
        if not (box / ".mutmut-cache").exists():
            raise SystemExit(f"{spec}: mutmut did not run:\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}")
        counts, survivors = _results(box)
        return {"module": spec, "tests": present, "counts": counts, "survivors": survivors, "wall_s": round(wall_s, 1)}
    finally:
        if not keep:
            shutil.rmtree(box, ignore_errors=True)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("modules", nargs="*", help=f"default: all of {', '.join(MODULES)}")
    parser.add_argument("--list", action="store_true", help="print the modules and their test subsets")
    parser.add_argument("--json", metavar="FILE", help="write the results as JSON")
    parser.add_argument("--keep", action="store_true", help="keep the sandbox (its .mutmut-cache holds every mutant's status)")
    parser.add_argument("--resume", metavar="DIR", help="carry on in a kept sandbox, e.g. after an interrupted run (one module)")
    args = parser.parse_args(argv)
    if args.list:
        for spec, tests in MODULES.items():
            print(f"{spec}: {' '.join(tests)}")
        return 0
    unknown = [m for m in args.modules if m not in MODULES]
    if unknown:
        parser.error(f"unknown module {unknown[0]!r} (valid: {', '.join(MODULES)})")
    if args.resume and len(args.modules) != 1:
        parser.error("--resume takes exactly one module")
    reports = []
    for spec in args.modules or list(MODULES):
        r = run_module(spec, Path(args.resume) if args.resume else None, keep=args.keep or bool(args.resume))
        reports.append(r)
        c = r["counts"]
        print(  # mutmut's "suspicious": killed, but the tests took much longer than unmutated
            f"{spec}: {c['ok_killed'] + c['ok_suspicious']} killed ({c['ok_suspicious']} slowly), {c['bad_survived']} survived,"
            f" {c['bad_timeout']} timed out ({r['wall_s']:.0f} s; tests: {' '.join(r['tests'])})",
            flush=True,
        )
        for s in r["survivors"]:
            print(f"  survivor {s['id']} at line {s['line']}: {s['source']}\n" + "\n".join("    " + x for x in s["diff"].splitlines()), flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(reports, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
