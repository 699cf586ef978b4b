"""Turning accepted SAMPLE frames into DummySamples: seq gaps counted, t_us unwrapped, samples
the firmware cannot send refused (`dummyarm.dummy.protocol.plausible`)."""

from __future__ import annotations

from collections import Counter

from dummyarm.dummy.firmware_constants import DA_RATE_MAX_HZ
from dummyarm.dummy.link import DummySample
from dummyarm.dummy.protocol import Sample, SeqTracker, Unwrapper
from dummyarm.dummy.protocol.plausible import impossible

# How far a dummy's clock may run slow against the host's: the Mega's ceramic resonator is good
# to about 0.5 %, doubled for margin. Plus micros()'s 4 us steps and the host clock's rounding.
CLOCK_TOLERANCE = 0.01
CLOCK_GRANULARITY_US = 1000
# A seq gap is loss only if the host time since the last sample could hold it: the firmware
# samples at most DA_RATE_MAX_HZ. Host time between two receipts falls short of the device time
# between the samples by as much as the earlier one waited in the bridge's and driver's buffers
# (a reader stalled on a loaded machine), which this allows for.
RECEIVE_DELAY_SLACK_S = 2.0


class SampleAssembler:
    """Per-link state between frames. Gaps are counted in `stats`; nothing is invented."""

    def __init__(self, stats: Counter[str], *, receive_times: bool = True) -> None:
        """`receive_times`: whether t_host_ns is when a frame arrived (a port), and so bounds how
        many samples a seq gap can hold; a file's decode times say nothing of that."""
        self.stats = stats
        self.receive_times = receive_times
        self.seq = SeqTracker()
        self._unwrap = Unwrapper()
        self.period_us: int | None = None  # from INFO; lets gaps longer than 2**16 show
        self.last_t_device_us: int | None = None
        self.last_t_us_raw = 0
        self.last_t_host_ns: int | None = None
        self.last_seq = 0
        self._jumped_run = 0  # consecutive samples whose clock disagreed with their seq
        self._seq_jump: int | None = None  # the last seq that jumped further than time allows
        self._jumped_since_run = 0  # such samples since the run's last one: each filled a slot

    def _clock_disagrees(self, seq: int, t_us: int) -> bool:
        """Whether seq continues the last sample's run while t_us does not move with it.

        The device's counter and its clock advance together (one period per seq), so a reading
        that moved otherwise is a bad stamp on this frame, not a restart: unwrapping against it
        would carry its error into every later sample. Three in a row are believed (a clock that
        really moved, such as a restart whose seq happened to look continuing).
        """
        if not self.period_us or self.last_t_device_us is None:
            return False
        step = (seq - self.last_seq) & 0xFFFF
        if step == 0 or step > 0x8000:
            return False
        moved_us = (t_us - self.last_t_us_raw + (1 << 31)) % (1 << 32) - (1 << 31)
        expected_us = step * self.period_us
        return (
            abs(moved_us - expected_us)
            > expected_us * CLOCK_TOLERANCE + self.period_us + CLOCK_GRANULARITY_US
        )

    def _seq_jumped(self, seq: int, t_host_ns: int) -> bool:
        """Whether seq moved on further than the host time since the last sample allows.

        Such a jump proves no loss (the samples it would skip cannot have been taken), so it is
        counted as a discontinuity and the run stays where it was, the sample taking the run's
        next slot (it arrived in it); a second sample continuing from the jumped seq shows the
        counter itself moved there, and the run follows it.
        """
        last = self.seq.last
        if last is None or self.last_t_host_ns is None or not self.receive_times:
            return False
        step = (seq - last) & 0xFFFF
        if step == 0 or step > 0x8000:
            return False
        allowed = self._loss_time_allows(t_host_ns)
        if step - 1 <= allowed:
            # The run goes on; the jumped samples between came in its slots and are not lost.
            self.seq.last = (last + min(self._jumped_since_run, step - 1)) & 0xFFFF
            self._seq_jump, self._jumped_since_run = None, 0
            return False
        if self._seq_jump is not None and 0 < (seq - self._seq_jump) & 0xFFFF <= allowed + 1:
            self.seq.last = self.last_seq = self._seq_jump  # the counter did move: follow it
            self._seq_jump, self._jumped_since_run = None, 0
            return False
        self._seq_jump = seq
        self._jumped_since_run += 1
        self.stats["seq_discontinuities"] += 1
        return True

    def _loss_time_allows(self, t_host_ns: int) -> int:
        """The most samples that can have been lost since the last one, by the host's clock."""
        assert self.last_t_host_ns is not None
        elapsed_s = max(0.0, (t_host_ns - self.last_t_host_ns) * 1e-9) + RECEIVE_DELAY_SLACK_S
        return int(elapsed_s * DA_RATE_MAX_HZ * (1 + CLOCK_TOLERANCE))

    def sample(self, seq: int, frame: Sample, t_host_ns: int) -> DummySample | None:
        """The sample `frame` carried, or None when its content is one the firmware cannot send
        (counted in `stats` under its reason; seq and clock still follow it)."""
        sample = self._assemble(seq, frame, t_host_ns)
        reason = impossible(frame)
        if reason is None:
            return sample
        self.stats[reason] += 1
        return None

    def _assemble(self, seq: int, frame: Sample, t_host_ns: int) -> DummySample:
        if self._seq_jumped(seq, t_host_ns):
            # Delivered as read, touching no state: the timeline judges its clock, and quarantines
            # it when its neighbours agree with each other and not with it.
            self.stats["samples"] += 1
            return DummySample(
                seq, self.unwrap_near(frame.t_us), frame.adc, frame.adc_bits, frame.flags, t_host_ns
            )
        if self._clock_disagrees(seq, frame.t_us) and self._jumped_run < 2:
            self._jumped_run += 1
            self.stats["clock_jumps"] += 1
            moved_us = (frame.t_us - self.last_t_us_raw + (1 << 31)) % (1 << 32) - (1 << 31)
            lost = self.seq.update(seq)  # its seq is sound: loss is still counted through it
            if lost:
                self.stats["gaps"] += 1
                self.stats["lost_samples"] += lost
            self.stats["samples"] += 1
            # Delivered as read (the capture's timeline quarantines it); the run goes on from
            # the last sample whose clock agreed.
            return DummySample(
                seq, self.last_t_device_us + moved_us, frame.adc, frame.adc_bits, frame.flags, t_host_ns
            )
        self._jumped_run = 0
        if self.last_t_device_us is not None and 0 < self.last_t_us_raw - frame.t_us <= 1 << 31:
            # The clock stepped back without wrapping: the device restarted and its boot INFO
            # was missed (damaged on the line). It booted about t_us before this sample.
            self.device_restarted(t_host_ns - frame.t_us * 1000)
        t_device_us = self._unwrap(frame.t_us)
        min_lost = 0
        if self.period_us and self.last_t_device_us is not None:
            min_lost = round((t_device_us - self.last_t_device_us) / self.period_us) - 1
            if self.receive_times and self.last_t_host_ns is not None:  # a wrap is loss only if time allows
                min_lost = min(min_lost, self._loss_time_allows(t_host_ns))
        lost = self.seq.update(seq, min_lost)
        if lost:
            self.stats["gaps"] += 1
            self.stats["lost_samples"] += lost
        self.stats["samples"] += 1
        self.last_t_device_us, self.last_t_us_raw, self.last_t_host_ns = t_device_us, frame.t_us, t_host_ns
        self.last_seq = seq
        return DummySample(seq, t_device_us, frame.adc, frame.adc_bits, frame.flags, t_host_ns)

    def booted(self, t_host_ns: int) -> None:
        """A boot INFO (seq 0) at host time t_host_ns. Before the session's first sample it is
        just where the run starts (opening a Mega's port resets it); after, a restart."""
        if self.stats["samples"]:
            self.device_restarted(t_host_ns)
        else:
            self.seq.reset()

    def continues_run(self, t_us: int, t_host_not_before_ns: int, t_host_ns: int) -> bool:
        """Across a reconnect: whether the device clock reading `t_us`, taken no earlier than
        host time `t_host_not_before_ns` (a PONG's, to a PING sent then) and received at
        `t_host_ns`, belongs to the run of the last sample. If not, the device restarted while
        the port was closed, its boot INFO unseen, and the restart is counted here.

        The test rests on causality, so load cannot fool it: the last sample was taken before it
        was received, the PONG's reading after the PING was sent, so a running clock advanced at
        least the host time between the two (less a resonator's tolerance). A restarted clock
        counts only from its boot, and falls short by the old run's uptime. An old run shorter
        than the PING's round trip cannot be told from a restart; it is taken as continuing,
        and its seq gap counted as loss.
        """
        if self.last_t_host_ns is None:
            return True  # no sample yet: there is nothing to continue or to bridge
        elapsed_device_us = (t_us - self.last_t_us_raw + (1 << 31)) % (1 << 32) - (1 << 31)
        min_elapsed_us = (t_host_not_before_ns - self.last_t_host_ns) / 1000
        if elapsed_device_us >= min_elapsed_us * (1 - CLOCK_TOLERANCE) - CLOCK_GRANULARITY_US:
            return True
        self.device_restarted(max(self.last_t_host_ns, t_host_ns - t_us * 1000))
        return False

    def device_restarted(self, t_boot_host_ns: int) -> None:
        """The device restarted at about host time `t_boot_host_ns`: seq and its clock start
        again from 0.

        t_device_us stays monotonic by continuing from the last sample plus the host time that
        passed until the boot; that bridge is an estimate, which is why the restart is counted.
        """
        self.stats["device_resets"] += 1
        self.seq.reset()
        if self.last_t_device_us is not None and self.last_t_host_ns is not None:
            self._unwrap.rebase(self.last_t_device_us + max(0, t_boot_host_ns - self.last_t_host_ns) // 1000)
        self.last_t_device_us = None

    def unwrap_near(self, t_us: int) -> int:
        """Unwrap a device time seen outside the sample stream (a PONG) near the latest sample."""
        if self.last_t_device_us is None:
            return t_us
        delta = (t_us - self.last_t_us_raw + (1 << 31)) % (1 << 32) - (1 << 31)
        return self.last_t_device_us + delta

    def pause(self) -> None:
        """Streaming stopped on purpose: the seq jump at the restart is not a loss."""
        self.seq.reset()
        self.last_t_device_us = None
