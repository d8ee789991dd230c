"""The project's own mutation check: plant one-line defects, run the tests that exercise each, count
the ones the suite catches.

Each defect in ``defects.yaml`` names a file, a line of it as it is (``find``, unique in the
file), the same line with a realistic defect (``replace``), its class, and the tests that
exercise that code. For each, a scratch copy of the project gets the defect, and pytest runs those
tests there (``-x``, one process); a defect is caught when they fail. The list is meant to be
honest: defects a person could write (a dropped divisor, a flipped sign, a margin forgotten), not
ones written to be caught.

    python tests/mutation/run.py [--only CLASS] [--jobs 2] [NAME ...]

Prints one line per defect and the catch rate per class and overall. Not collected by pytest.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import os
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


def load_defects(path: Path) -> list[dict]:
    defects = yaml.safe_load(path.read_text(encoding="utf-8"))
    for d in defects:
        source = (ROOT / d["file"]).read_text(encoding="utf-8")
        count = source.count(d["find"])
        if count != 1:
            raise SystemExit(f"{path}: defect {d['name']}: 'find' occurs {count} times in {d['file']} "
                             "(expected exactly once)")
    return defects


def run_one(defect: dict, timeout: float) -> tuple[dict, str, float]:
    """('caught' | 'survived' | 'timeout', seconds) of one defect, in a scratch copy."""
    started = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="oed-mutant-") as scratch:
        tree = Path(scratch) / "oed-project"
        shutil.copytree(ROOT, tree, ignore=IGNORE)
        target = tree / defect["file"]
        target.write_text(target.read_text(encoding="utf-8").replace(defect["find"], defect["replace"]),
                          encoding="utf-8")
        env = {**os.environ, "PYTHONPATH": str(tree), "OED_COMPILE": "0"}
        command = [sys.executable, "-m", "pytest", "-q", "-x", "-n", "0", "-p", "no:cacheprovider",
                   *defect["tests"]]
        try:
            result = subprocess.run(command, cwd=tree, env=env, capture_output=True, text=True,
                                    timeout=timeout)
            outcome = "caught" if result.returncode != 0 else "survived"
        except subprocess.TimeoutExpired:
            outcome = "timeout"
    return defect, outcome, time.perf_counter() - started


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("names", nargs="*", help="only these defects (by name)")
    parser.add_argument("--only", metavar="CLASS", help="only the defects of this class")
    parser.add_argument("--jobs", type=int, default=2, help="defects checked at once (default 2)")
    parser.add_argument("--timeout", type=float, default=600.0, help="s per defect (default 600)")
    parser.add_argument("--defects", type=Path, default=Path(__file__).with_name("defects.yaml"))
    args = parser.parse_args()
    defects = [d for d in load_defects(args.defects)
               if (not args.names or d["name"] in args.names) and (not args.only or d["class"] == args.only)]
    outcomes: dict[str, list[str]] = {}
    with concurrent.futures.ThreadPoolExecutor(max_workers=args.jobs) as pool:
        for defect, outcome, seconds in pool.map(lambda d: run_one(d, args.timeout), defects):
            outcomes.setdefault(defect["class"], []).append(outcome)
            print(f"{outcome:8s} {seconds:6.1f} s  [{defect['class']}] {defect['name']}: {defect['file']}",
                  flush=True)
    total = sum(len(v) for v in outcomes.values())
    caught = sum(v.count("caught") for v in outcomes.values())
    print("\n| class | caught | defects |\n| --- | --- | --- |")
    for name, results in sorted(outcomes.items()):
        print(f"| {name} | {results.count('caught')} | {len(results)} |")
    print(f"| all | {caught} ({100 * caught / max(total, 1):.0f} %) | {total} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
