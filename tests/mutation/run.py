"""The project's own mutation check: plant one-line defects, run the tests that exercise each, count
the ones the suite catches.

Each defect in ``defects.yaml`` names a file, a line of it as it is (``find``, unique in the
file), the same line with a realistic defect (``replace``), its class, and the tests that
exercise that code. For each, a scratch copy of the project gets the defect, and pytest runs those
tests there (``-x``, one process); a defect is caught when they fail. The list is meant to be
honest: defects a person could write (a dropped divisor, a flipped sign, a margin forgotten), not
ones written to be caught.

A defect counts as caught only when its tests fail (pytest's exit code 1) or the mutant no longer
imports or collects (2) or crashes the run (killed by a signal), both shown as ``caught*``; each
run may take at most ``--memory`` GB of address space (a mutant whose arrays grow without end
fails there, not on the machine's memory); a test path that does not exist or selects nothing
(4, 5) is an error of the list, not a catch. Before the defects, each distinct set of tests runs
once on the unchanged tree (``--no-baseline`` skips it): a set that already fails would "catch"
every defect, so the run stops there.

    python tests/mutation/run.py [--only CLASS] [--jobs 2] [--no-baseline] [NAME ...]

Prints one line per defect and the catch rate per class and overall; exits 1 when a defect's
tests fail on the unchanged tree or cannot run. Not collected by pytest (not a ``test_*.py``).
"""

from __future__ import annotations

import argparse
import concurrent.futures
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[2]
IGNORE = shutil.ignore_patterns(".venv", ".git", "__pycache__", "out", "*.egg-info", ".pytest_cache",
                                ".ruff_cache")


KEYS = {"name", "class", "file", "find", "replace", "tests"}


def load_defects(path: Path) -> list[dict]:
    """The list, checked: every key there, names unique, ``find`` one whole line occurring once in
    its file, ``replace`` one different line, every test file present. Every problem of the list is
    reported at once (a refresh after the code moved finds all the stale ``find`` in one run)."""
    defects = yaml.safe_load(path.read_text(encoding="utf-8"))
    names, problems = set(), []
    for d in defects:
        where = f"{path}: defect {d.get('name')!r}"
        if set(d) - {"note"} != KEYS:
            problems.append(f"{where}: keys {sorted(d)}, expected {sorted(KEYS)} (and an optional note)")
            continue
        if d["name"] in names:
            problems.append(f"{where}: the name is used twice")
        names.add(d["name"])
        if "\n" in d["find"] or "\n" in d["replace"] or d["find"] == d["replace"]:
            problems.append(f"{where}: 'find' and 'replace' must be two different single lines")
        source = ROOT / d["file"]
        lines = source.read_text(encoding="utf-8").splitlines() if source.exists() else []
        count = sum(d["find"] in line for line in lines)
        if count != 1:
            problems.append(f"{where}: 'find' occurs on {count} lines of {d['file']} (expected exactly one)")
        for test in d["tests"]:
            if not (ROOT / test.split("::")[0]).exists():
                problems.append(f"{where}: no test file {test}")
    if problems:
        raise SystemExit("\n".join(problems))
    return defects


#: GB of address space each pytest run may take (``--memory``): a mutant that makes a loop grow
#: its arrays without end fails with a MemoryError instead of taking the machine's memory.
MEMORY_GB = 4.0


def _pytest(tree: Path, tests: list[str], timeout: float) -> int | None:
    """pytest's exit code for ``tests`` in ``tree`` (one process, stop at the first failure, at
    most MEMORY_GB of address space), or None on timeout."""
    env = {**os.environ, "PYTHONPATH": str(tree), "OED_COMPILE": "0"}
    command = [sys.executable, "-m", "pytest", "-q", "-x", "-n", "0", "-p", "no:cacheprovider", *tests]
    limit = int(MEMORY_GB * 2**30)

    def cap() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

    try:
        return subprocess.run(command, cwd=tree, env=env, capture_output=True, text=True,
                              timeout=timeout, preexec_fn=cap).returncode
    except subprocess.TimeoutExpired:
        return None


#: pytest's exit codes → the outcome of a defect (killed by a signal, < 0: ``caught*`` too)
OUTCOMES = {0: "survived", 1: "caught", 2: "caught*", 3: "error", 4: "error", 5: "error", None: "timeout"}


def _outcome(code: int | None) -> str:
    return "caught*" if code is not None and code < 0 else OUTCOMES.get(code, "error")


def run_one(defect: dict, timeout: float) -> tuple[dict, str, float]:
    """('caught' | 'caught*' | 'survived' | 'timeout' | 'error', seconds) of one defect, in a
    scratch copy of the project."""
    started = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="oed-mutant-") as scratch:
        tree = Path(scratch) / "oed-project"
        shutil.copytree(ROOT, tree, ignore=IGNORE)
        target = tree / defect["file"]
        source = target.read_text(encoding="utf-8")
        mutated = source.replace(defect["find"], defect["replace"])
        assert mutated != source, defect["name"]
        target.write_text(mutated, encoding="utf-8")
        outcome = _outcome(_pytest(tree, defect["tests"], timeout))
    return defect, outcome, time.perf_counter() - started


def baseline(defects: list[dict], timeout: float, jobs: int) -> list[str]:
    """The distinct test sets that do not pass on the unchanged tree (with their exit codes)."""
    sets = sorted({tuple(d["tests"]) for d in defects})
    with concurrent.futures.ThreadPoolExecutor(max_workers=jobs) as pool:
        codes = list(pool.map(lambda tests: _pytest(ROOT, list(tests), timeout), sets))
    return [f"{' '.join(tests)} (exit {code})" for tests, code in zip(sets, codes, strict=True) if code != 0]


def main() -> int:
    global MEMORY_GB
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("names", nargs="*", help="only these defects (by name)")
    parser.add_argument("--only", metavar="CLASS", help="only the defects of this class")
    parser.add_argument("--jobs", type=int, default=2, help="defects checked at once (default 2)")
    parser.add_argument("--timeout", type=float, default=600.0, help="s per defect (default 600)")
    parser.add_argument("--defects", type=Path, default=Path(__file__).with_name("defects.yaml"))
    parser.add_argument("--memory", type=float, default=MEMORY_GB,
                        help=f"GB of address space per pytest run (default {MEMORY_GB:g})")
    parser.add_argument("--no-baseline", action="store_true",
                        help="skip running each test set on the unchanged tree first")
    args = parser.parse_args()
    MEMORY_GB = args.memory
    defects = [d for d in load_defects(args.defects)
               if (not args.names or d["name"] in args.names) and (not args.only or d["class"] == args.only)]
    unknown = set(args.names) - {d["name"] for d in defects}
    if unknown:
        raise SystemExit(f"no defect named {', '.join(sorted(unknown))}")
    if not args.no_baseline:
        failing = baseline(defects, args.timeout, args.jobs)
        if failing:
            print("these tests fail on the unchanged tree, so they would catch any defect:\n  "
                  + "\n  ".join(failing))
            return 1
    outcomes: dict[str, list[str]] = {}
    with concurrent.futures.ThreadPoolExecutor(max_workers=args.jobs) as pool:
        for defect, outcome, seconds in pool.map(lambda d: run_one(d, args.timeout), defects):
            outcomes.setdefault(defect["class"], []).append(outcome)
            print(f"{outcome:8s} {seconds:6.1f} s  [{defect['class']}] {defect['name']}: {defect['file']}",
                  flush=True)
    def caught(results: list[str]) -> int:
        return sum(r.startswith("caught") for r in results)

    total = sum(len(v) for v in outcomes.values())
    print("\n| class | caught | defects |\n| --- | --- | --- |")
    for name, results in sorted(outcomes.items()):
        print(f"| {name} | {caught(results)} | {len(results)} |")
    everything = [r for v in outcomes.values() for r in v]
    print(f"| all | {caught(everything)} ({100 * caught(everything) / max(total, 1):.0f} %) | {total} |")
    return 1 if "error" in everything else 0


if __name__ == "__main__":
    sys.exit(main())
