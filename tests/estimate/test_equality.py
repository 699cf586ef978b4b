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
from estimate_equality import compare, differences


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
