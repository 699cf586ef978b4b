"""A dead sampling timer is caught by the watchdog: the board resets, says why, and streams again.

The harness's fault injection clears TIMSK1 behind the firmware's back at 0.5 s; the firmware
feeds its 500 ms watchdog only while sampling instants keep coming.
"""

from __future__ import annotations

from pathlib import Path

from dummyarm.dummy.protocol import Ack, Info, ResetStats, SampleFlag

from tests.support.simboard import PtyDevice, decode, require_binaries, run_sim

WDRF = 0x08  # MCUSR bit 3


def test_watchdog_resets_a_stalled_sampler() -> None:
    require_binaries()
    out, _ = run_sim("--duration", "2", "--stop-timer-at", "0.5")
    frames = decode(out).frames
    boots = [i for i, d in enumerate(frames) if isinstance(d.frame, Info)]
    assert len(boots) == 2, "exactly one watchdog reset"
    before, after = frames[1 : boots[1]], frames[boots[1] + 1 :]
    assert frames[boots[0]].frame.reset_cause & WDRF == 0
    assert frames[boots[1]].frame.reset_cause & WDRF
    assert before[-1].frame.t_us < 500_000  # nothing sampled once the timer died
    assert all(not s.frame.flags & SampleFlag.WDT_RESET for s in before)
    assert after[0].seq == 0 and len(after) > 50
    assert all(s.frame.flags & SampleFlag.WDT_RESET for s in after)


def test_reset_stats_clears_the_watchdog_flag(tmp_path: Path) -> None:
    require_binaries()
    dev = PtyDevice(tmp_path, "--stop-timer-at", "0.2")
    try:
        reboot = dev.wait_reply(0)
        while not (isinstance(reboot.frame, Info) and reboot.frame.reset_cause & WDRF):
            reboot = dev.wait_reply(0)
        assert dev.collect(3)[-1].frame.flags & SampleFlag.WDT_RESET  # sticky
        assert dev.command(ResetStats()).frame == Ack(ResetStats.TYPE)
        assert not dev.collect(3)[-1].frame.flags & SampleFlag.WDT_RESET
    finally:
        dev.close()
