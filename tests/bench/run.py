"""Run every benchmark in tests/bench and print its tables (`make bench`).

Each bench is a standalone script; they run one after another, each in a process of its own, so
their figures are taken under the same conditions and one bench's imports or globals cannot
change another's. `python tests/bench/run.py --quick [NAME...]` runs each at its smallest size
(`QUICK_ARGS`), as the suite does (tests/test_benches_quick.py), so an import or API change breaks
a test and not a bench nobody runs.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent

# The arguments that give each bench its smallest size: every section runs, on the least data
# that still exercises it. A bench that is not listed here fails the suite.
QUICK_ARGS: dict[str, list[str]] = {
    "capture_bench": ["--seconds", "0.5", "--repeats", "1"],
    "estimate_bench": ["1"],
    "estimate_decimation_bench": ["--paths", "1"],
    "estimate_equality": ["1", "--cases", "1"],  # tests/estimate/test_equality.py compares 3
    "estimate_memory": ["10000"],
    "estimate_online_bench": ["--quick"],
    "estimate_trust": ["--paths", "1"],
    "firmware_bench": ["--quick"],
    "fri_bench": ["--seconds", "0.3"],
    "fri_cycle_bench": ["--seconds", "0.2"],
    "fri_session_bench": ["--sessions", "1"],
    "host_link_bench": ["--quick"],
    "identify_bench": ["--sizes", "1", "--seeds", "0", "--speed", "0.4", "--no-patient"],
    "live_view_bench": ["--seconds", "2", "--rows", "before", "identify"],
    "ring_lock_bench": ["--sizes", "300/200", "--speed", "0.4", "--rings", "4"],
    "ls_row_study": ["--quick"],
    "soak_bench": ["--minutes", "0.1", "--fault-every-s", "2"],
    "twin_bench": ["--quick"],
}


def benches() -> list[Path]:
    """Every bench script here (this runner aside)."""
    return sorted(p for p in HERE.glob("*.py") if p.stem != "run")


def command(path: Path, quick: bool) -> list[str]:
    return [sys.executable, str(path), *(QUICK_ARGS[path.stem] if quick else [])]


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    quick = "--quick" in args
    names = [a for a in args if a != "--quick"]
    failed = []
    for path in benches():
        if names and path.stem not in names:
            continue
        print(f"\n=== {path.stem}{' (quick)' if quick else ''} ===", flush=True)
        start = time.perf_counter()
        # one broken bench must not hide the others' tables
        rc = subprocess.run(command(path, quick), cwd=HERE.parents[1]).returncode
        if rc != 0:
            failed.append(path.stem)
            print(f"{path.stem} failed: exit {rc}", file=sys.stderr)
        print(f"({path.stem}: {time.perf_counter() - start:.1f} s)", flush=True)
    if failed:
        print(f"\nbenchmarks that failed: {', '.join(failed)}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
