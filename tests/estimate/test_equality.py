"""The smallest size of tests/bench/estimate_equality.py: every method's outputs as recorded.

The golden file was written before the estimators were made faster and given one interface
(issue #22, #18); a change that moves any output on the trust family by more than 1e-6 mm, or
changes a flag, reason or warning, fails here. The bench compares all 36 paths.
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
from estimate_equality import compare, differences, estimate_differences


def test_every_method_gives_the_recorded_outputs_on_the_first_trust_paths():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert compare(n_specs=1, n_cases=3) == []


def test_the_comparison_sees_a_change_beyond_the_tolerance():
    want = {"l1_mm": 300.0, "determined_reason": {"l1": "x"}, "pose": [[1.0, None]]}
    assert (
        differences(want, {"l1_mm": 300.0 + 5e-7, "determined_reason": {"l1": "x"}, "pose": [[1.0, None]]})
        == []
    )
    assert differences(want, {"l1_mm": 300.001, "determined_reason": {"l1": "x"}, "pose": [[1.0, None]]})
    assert differences(want, {"l1_mm": 300.0, "determined_reason": {"l1": "y"}, "pose": [[1.0, None]]})
    assert differences(want, {"l1_mm": 300.0, "determined_reason": {"l1": "x"}, "pose": [[1.0, 2.0]]})


def test_an_undetermined_quantity_may_move_on_its_flat_floor_but_no_flag_word_or_determined_value():
    want = {
        "l1_mm": 1995.8,
        "l1_ci95_mm": [-20682.1, 24673.7],
        "l1_determined": False,
        "l2_mm": 182.2,
        "l2_determined": True,
        "determined_reason": {"l1": "l_h1 not determined: half-width 22677.9 mm > 10 mm"},
        "diagnostics": {"residual_rms_mm": 0.35},
    }

    def moved(**change: object) -> dict:
        return {**want, **change}

    # another numeric build: the undetermined l_h1 and its interval slide, its reason's number too
    drift = moved(
        l1_mm=1995.8007,
        l1_ci95_mm=[-20682.4, 24674.0],
        determined_reason={"l1": "l_h1 not determined: half-width 22678.2 mm > 10 mm"},
        diagnostics={"residual_rms_mm": 0.36},
    )
    assert estimate_differences(want, drift, "p") == []
    assert estimate_differences(want, moved(l2_mm=182.2 + 1e-5), "p")  # a determined value
    assert estimate_differences(want, moved(l1_mm=2010.0), "p")  # beyond the floor's drift
    assert estimate_differences(want, moved(l1_determined=True), "p")
    reworded = {"l1": "l_h1 not determined: half-width 22677.9 mm > 20 mm"}
    assert estimate_differences(want, moved(determined_reason=reworded), "p")
    everything = {**want, "l1_determined": True, "shoulder_determined": True}  # diagnostics count
    assert estimate_differences(everything, {**everything, "diagnostics": {"residual_rms_mm": 0.36}}, "p")
