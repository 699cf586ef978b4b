"""Every estimator's outputs on a fixed, seeded part of the trust family, to check a change keeps them.

The trust family (tests/bench/estimate_trust.py) is what the intervals and flags were calibrated
on; a change made for speed or for the interface must leave every output there as it was (to
1e-6 mm; `estimate_differences` says what another numpy/scipy build may move). The clean twin
paths of three family sizes are stored in tests/estimate/data/ (so a change to the twin's physics
does not move the inputs), perturbed by the trust bench's own cases with its seeds, and every
method (ht, ls, fit, fit3d) is run on each. The outputs (lengths, shoulder, intervals, flags,
reasons, warnings, diagnostics, and a fingerprint of the per-sample pose) are compared with the
golden file written before the change.

    python tests/bench/estimate_equality.py            # compare all 36 paths, print a table
    python tests/bench/estimate_equality.py 1          # the first path's 12 cases
    python tests/bench/estimate_equality.py 1 --cases 1   # the smallest size: one case, all methods
    python tests/bench/estimate_equality.py --write    # re-record the golden file (after a
                                                       # change that is meant to move outputs)
    python tests/bench/estimate_equality.py --record-paths   # regenerate the inputs from the twin
"""

from __future__ import annotations

import itertools
import json
import re
import sys
import time
import warnings
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from dummyarm.arm.path import GraspPath
from dummyarm.arm.truth import Truth
from dummyarm.errors import DummyarmError
from dummyarm.estimate import estimate

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1]))  # the repository root: the trust cases use tests/support
sys.path.insert(0, str(HERE))
from estimate_trust import cases  # noqa: E402  (the trust family's own perturbations and seeds)

DATA = HERE.parent / "estimate" / "data"
PATHS_FILE = DATA / "equality_paths.npz"
GOLDEN_FILE = DATA / "equality_golden.json"
SPEC_INDEX = (0, 22, 44)  # family_specs(): 270/180 K100, 300/190 K130, 330/200 K160
METHODS = ("ht", "ls", "fit", "fit3d")
TOL_MM = 1e-6
# Another LAPACK/BLAS or scipy build moves even a determined output by parts in 1e9 (today's
# fresh install moved l_h2's 182.2 mm bound by 1.0e-6 mm): allowed on top of TOL_MM.
TOL_REL = 1e-8
# An undetermined quantity lies somewhere on the flat floor of its fit (a 95 % interval metres wide
# on the shortest lifts), and where to its last digits is the numeric build's, not our code's (the
# same install moved such an l_h1 of 1 996 mm by 7e-4 mm and its bound of -24 622 mm by 0.25 mm).
LOOSE_REL = 1e-3
QUANTITY_FIELDS = {
    "l1": ("l1_mm", "l1_ci95_mm"),
    "l2": ("l2_mm", "l2_ci95_mm"),
    "shoulder": tuple(f"shoulder_{a}_{s}" for a in "xyz" for s in ("mm", "ci95_mm")),
}
NUMBER = re.compile(r"-?\d+(?:\.(\d+))?")
PROBES = 7  # per-sample arrays are fingerprinted by their sum, sum of squares and these many samples


def record_paths() -> None:
    from dummyarm.twin.paths import family_specs, twin_path

    arrays = {}
    for i in SPEC_INDEX:
        spec = family_specs()[i]
        path, truth = twin_path(spec, cache_dir=None)
        for k in ("t_s", "x_mm", "z_mm", "psi_rad"):
            arrays[f"{i}_{k}"] = getattr(path, k)
        arrays[f"{i}_truth"] = np.array([truth.l1_mm, truth.l2_mm, truth.shoulder_x_mm, truth.shoulder_z_mm])
        arrays[f"{i}_q1"], arrays[f"{i}_q2"] = truth.q1_rad, truth.q2_rad
    DATA.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(PATHS_FILE, **arrays)


def family(
    n_specs: int = len(SPEC_INDEX), n_cases: int | None = None
) -> Iterator[tuple[str, GraspPath, Truth]]:
    with np.load(PATHS_FILE) as f:
        for i in SPEC_INDEX[:n_specs]:
            path = GraspPath(*(f[f"{i}_{k}"] for k in ("t_s", "x_mm", "z_mm", "psi_rad")))
            lengths = f[f"{i}_truth"]
            truth = Truth(*(float(v) for v in lengths), f[f"{i}_q1"], f[f"{i}_q2"])
            rng = np.random.default_rng(i)  # the trust bench seeds each family path by its index
            for name, p, t in itertools.islice(cases(rng, path, truth), n_cases):
                yield f"{i}/{name}", p, t


def _fingerprint(a: np.ndarray) -> list[float | None]:
    a = np.asarray(a, dtype=float).ravel()
    probe = a[np.linspace(0, a.size - 1, PROBES).astype(int)]
    return [_num(v) for v in (np.nansum(a), np.nansum(a**2), *probe)]


def _num(v: object) -> float | None:
    return None if v is None or not np.isfinite(float(v)) else float(v)


def outputs(path: GraspPath, method: str) -> dict[str, object]:
    """Everything an estimator returns but its runtime, as JSON."""
    try:
        r = estimate(path, method)
    except DummyarmError as e:
        return {"error": str(e)}
    out = r.to_json()
    out.pop("runtime_s")
    out["pose"] = [_fingerprint(a) for a in (r.elbow_xz_mm, r.q1_rad, r.q2_rad)]
    return out


def run(
    n_specs: int = len(SPEC_INDEX), n_cases: int | None = None
) -> tuple[dict[str, dict[str, object]], dict[str, float]]:
    got: dict[str, dict[str, object]] = {}
    seconds = dict.fromkeys(METHODS, 0.0)
    for name, p, _ in family(n_specs, n_cases):
        for m in METHODS:
            t = time.perf_counter()
            got[f"{name}/{m}"] = outputs(p, m)
            seconds[m] += time.perf_counter() - t
    return got, seconds


def estimate_differences(want: dict, got: dict, where: str) -> list[str]:
    """Where an estimate differs from its recorded self: every flag, error and word exactly, every
    determined quantity and the per-sample pose to TOL_MM (+ TOL_REL); an undetermined quantity to
    LOOSE_REL of its size; the numbers of reasons and warnings to LOOSE_REL or one unit of their
    last printed digit (their quantities are compared above). Diagnostics are compared (to
    LOOSE_REL) where every quantity is determined: beside an undetermined one they describe a point
    on the fit's flat floor, and which near-equal rival basin a multi-start meets there too."""
    if "error" in want or "error" in got:
        return differences(want, got, where)
    loose = {
        f for q, fields in QUANTITY_FIELDS.items() if want.get(f"{q}_determined") is False for f in fields
    }
    all_determined = all(want.get(f"{q}_determined") is True for q in QUANTITY_FIELDS)
    out = [f"{where}.{k}: missing" for k in want.keys() - got.keys()]
    out += [f"{where}.{k}: new" for k in got.keys() - want.keys()]
    for k in sorted(want.keys() & got.keys()):
        here = f"{where}.{k}"
        if k in loose:
            out += differences(want[k], got[k], here, TOL_MM, LOOSE_REL)
        elif k in ("determined_reason", "warnings"):
            out += _text_differences(want[k], got[k], here)
        elif k == "diagnostics":
            out += differences(want[k], got[k], here, TOL_MM, LOOSE_REL) if all_determined else []
        elif k == "pose" and isinstance(want.get("n_samples"), int):
            out += _pose_differences(want[k], got[k], here, want["n_samples"], TOL_MM)
        else:
            out += differences(want[k], got[k], here)
    return out


def _text_differences(want: object, got: object, where: str) -> list[str]:
    if isinstance(want, dict) and isinstance(got, dict) and want.keys() == got.keys():
        return [d for k in sorted(want) for d in _text_differences(want[k], got[k], f"{where}.{k}")]
    if isinstance(want, list) and isinstance(got, list) and len(want) == len(got):
        return [
            d
            for i, (a, b) in enumerate(zip(want, got, strict=True))
            for d in _text_differences(a, b, f"{where}[{i}]")
        ]
    if not (isinstance(want, str) and isinstance(got, str)):
        return [] if want == got else [f"{where}: {want!r} -> {got!r}"]
    same_words = NUMBER.sub("#", want) == NUMBER.sub("#", got)
    a, b = list(NUMBER.finditer(want)), list(NUMBER.finditer(got))
    same_numbers = len(a) == len(b) and all(
        abs(float(x[0]) - float(y[0])) <= max(LOOSE_REL * abs(float(x[0])), 10.0 ** -len(x[1] or "")) + 1e-12
        for x, y in zip(a, b, strict=True)
    )
    return [] if same_words and same_numbers else [f"{where}: {want!r} -> {got!r}"]


def differences(
    want: object, got: object, where: str = "", tol: float = TOL_MM, rel: float = TOL_REL
) -> list[str]:
    """Where two outputs differ: numbers by more than `tol` (mm) + `rel` of their size, anything
    else at all.

    A per-sample array's fingerprint is (sum, sum of squares, samples): its sum may move by
    N * tol and its sum of squares by 2 sqrt(N * sum of squares) * tol (Cauchy-Schwarz) when every
    sample moves by at most tol.
    """
    if isinstance(want, dict) and isinstance(got, dict):
        out = [f"{where}.{k}: missing" for k in want.keys() - got.keys()]
        out += [f"{where}.{k}: new" for k in got.keys() - want.keys()]
        for k in want.keys() & got.keys():
            if k == "pose" and isinstance(want.get("n_samples"), int):
                out += _pose_differences(want[k], got[k], f"{where}.pose", want["n_samples"], tol)
            else:
                out += differences(want[k], got[k], f"{where}.{k}", tol, rel)
        return out
    if isinstance(want, list) and isinstance(got, list) and len(want) == len(got):
        pairs = enumerate(zip(want, got, strict=True))
        return [d for i, (a, b) in pairs for d in differences(a, b, f"{where}[{i}]", tol, rel)]
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in (want, got)):
        close = abs(want - got) <= tol + rel * max(abs(want), abs(got))
        return [] if close else [f"{where}: {want!r} -> {got!r}"]
    return [] if want == got else [f"{where}: {want!r} -> {got!r}"]


def _pose_differences(want: list, got: list, where: str, n: int, tol: float) -> list[str]:
    out = []
    for k, (w, g) in enumerate(zip(want, got, strict=True)):
        size = n * (2 if k == 0 else 1)  # the elbow's (x, z) has two values a sample
        tol_sum = size * tol
        tol_sq = 2.0 * np.sqrt(size * abs(w[1])) * tol if w[1] is not None else tol
        out += differences(w[0], g[0], f"{where}[{k}].sum", tol_sum)
        out += differences(w[1], g[1], f"{where}[{k}].sum_sq", tol_sq)
        out += differences(w[2:], g[2:], f"{where}[{k}].samples", tol)
    return out


def compare(n_specs: int, n_cases: int | None = None) -> list[str]:
    """Every differing output, after printing a table; [] when all are as recorded."""
    golden = json.loads(GOLDEN_FILE.read_text())
    got, seconds = run(n_specs, n_cases)
    diffs = [d for key, out in got.items() for d in estimate_differences(golden[key], out, key)]
    print(f"{len(got)} estimates on {len(got) // len(METHODS)} trust-family paths, tolerance {TOL_MM:g} mm")
    print(f"{'method':6} {'seconds':>8} {'differing':>10}")
    for m in METHODS:
        n = sum(1 for d in diffs if d.split(".")[0].endswith(f"/{m}"))
        print(f"{m:6} {seconds[m]:>8.2f} {n:>10}")
    for d in diffs[:30]:
        print("  " + d)
    return diffs


def main(n_specs: int = len(SPEC_INDEX), n_cases: int | None = None) -> int:
    warnings.simplefilter("ignore")
    if "--record-paths" in sys.argv:
        record_paths()
    if "--write" in sys.argv:
        got, _ = run()
        lines = (f"{json.dumps(k)}: {json.dumps(got[k], sort_keys=True)}" for k in sorted(got))
        GOLDEN_FILE.write_text("{\n" + ",\n".join(lines) + "\n}\n")  # one estimate a line
        print(f"wrote {len(got)} outputs to {GOLDEN_FILE}")
        return 0
    return 1 if compare(n_specs, n_cases) else 0


if __name__ == "__main__":
    args = sys.argv[1:]
    n_cases = int(args.pop(args.index("--cases") + 1)) if "--cases" in args else None
    sizes = [a for a in args if a.isdigit()]
    sys.exit(main(int(sizes[0]) if sizes else len(SPEC_INDEX), n_cases))
