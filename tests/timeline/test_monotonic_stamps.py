"""Stamps keep the samples' order through backward corrections of the clock mapping."""

import numpy as np
from dummyarm.timeline import MonotonicStamps


def test_a_backward_step_is_slewed_out_and_forward_steps_pass():
    period_ns = 10_000_000
    device = np.arange(200) * period_ns
    mapped = device + 5_000_000  # receive times: 5 ms of transport latency ...
    mapped[50:] -= 4_500_000  # ... until the first fit takes 4.5 ms of it out (a step back)
    mapped[150:] += 2_000_000  # a later refit moving forward
    stamps = MonotonicStamps()
    out = np.array([stamps(int(m), int(d)) for m, d in zip(mapped, device, strict=True)])
    assert (np.diff(out) > 0).all()
    # Slewed at 90 % of the device's elapsed time: 1 ms gained per 10 ms sample.
    assert np.diff(out)[49:53].tolist() == [9_000_000] * 4 and out[54] == mapped[54]
    assert (out[60:150] == mapped[60:150]).all() and (out[150:] == mapped[150:]).all()
    assert (out >= mapped).all()


def test_a_device_clock_that_restarts_still_gives_increasing_stamps():
    stamps = MonotonicStamps()
    first = stamps(1_000, 5_000_000)
    assert stamps(900, 0) > first  # the device reset its clock; order is kept, by 1 ns at least
