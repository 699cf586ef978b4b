"""The session ends once the arm is at rest: the robot's measured joints still, not just its command."""

from __future__ import annotations

import numpy as np
from dummyarm.identify.loop import REST_HOLD_S, REST_SETTLE_MAX_S, REST_STILL_RAD, RestWatch

PERIOD_NS = 10_000_000  # the twin's FRI period


def _feed(watch: RestWatch, joints: np.ndarray) -> list[bool]:
    """One sample a period from the command's rest on; whether the session may end after each."""
    ended = []
    for k, q in enumerate(joints):
        t_ns = k * PERIOD_NS
        watch.sample(t_ns, q)
        ended.append(watch.ended(t_ns * 1e-9))
    return ended


def test_a_dummy_still_creeping_after_the_command_rests_keeps_the_session_open():
    # the forearm comes down the last 6 degrees over 2 s after the command reached rest, then stays
    t = np.arange(0.0, 4.0, PERIOD_NS * 1e-9)
    a2 = np.radians(6.0) * np.clip(1.0 - t / 2.0, 0.0, None)
    joints = np.zeros((t.size, 7))
    joints[:, 1] = a2
    watch = RestWatch()
    ended = _feed(watch, joints)
    first = ended.index(True)
    assert t[first] >= 2.0 + 0.9 * REST_HOLD_S  # not before the joints are still for the hold
    assert t[first] <= 2.0 + REST_HOLD_S + 0.05
    assert watch.settle_s == t[first]  # when it first ended


def test_an_arm_at_rest_at_once_ends_after_the_hold():
    watch = RestWatch()
    ended = _feed(watch, np.full((100, 7), 0.3))
    assert not any(ended[: int(REST_HOLD_S / (PERIOD_NS * 1e-9)) - 1]) and any(ended)


def test_an_arm_that_never_settles_ends_at_the_longest_wait_without_a_settle_time():
    n = int((REST_SETTLE_MAX_S + 1.0) / (PERIOD_NS * 1e-9))
    joints = np.zeros((n, 7))
    joints[:, 3] = 3 * REST_STILL_RAD * np.sin(np.arange(n) * PERIOD_NS * 1e-9 * 2 * np.pi)  # 1 Hz sway
    watch = RestWatch()
    ended = _feed(watch, joints)
    first = ended.index(True)
    assert abs(first * PERIOD_NS * 1e-9 - REST_SETTLE_MAX_S) <= 0.02
    assert watch.settle_s is None
