"""Sensor models of the bench: the dummy's potentiometers and the robot's joint encoders.

A potentiometer turns the joint angle into a wiper voltage through its own gain and offset (the
nominal two-point calibration of params.toml, optionally perturbed per joint, as a real dummy's
pots sit a few counts off their nominal mounting); a printed joint may show backlash (the wiper
lags the joint by up to half the play). The 10-bit quantisation and the converter's noise belong
to the ADC, which is the emulated dummy's (dummyarm.dummy.emulator) or the real firmware's in
simavr: this model hands them fractional counts or millivolts.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dummyarm.params import HardwareParams

ADC_FULL_SCALE = 1024  # 10-bit converter: counts = V_in / V_ref * 1024
VREF_MV = 5000.0


@dataclass
class PotentiometerModel:
    """Per joint: angle = gain * counts + offset (the wiring of this dummy), with optional backlash."""

    gain_rad_per_count: np.ndarray
    offset_rad: np.ndarray
    backlash_rad: np.ndarray

    @classmethod
    def of(
        cls,
        params: HardwareParams,
        seed: int | None = None,
        gain_error: float = 0.0,
        offset_error_counts: float = 0.0,
        backlash_deg: float = 0.0,
    ) -> PotentiometerModel:
        """The nominal calibration of `params`; with a seed, each joint off by up to the given errors."""
        gain = np.array([j.nominal_gain_rad_per_count for j in params.joints])
        offset = np.array([j.nominal_offset_rad for j in params.joints])
        if seed is not None and (gain_error or offset_error_counts):
            rng = np.random.default_rng(seed)
            gain = gain * (1 + rng.uniform(-gain_error, gain_error, gain.size))
            offset = offset + gain * rng.uniform(-offset_error_counts, offset_error_counts, gain.size)
        return cls(gain, offset, np.full(gain.size, np.radians(backlash_deg)))

    def __post_init__(self) -> None:
        self._wiper_rad: np.ndarray | None = None

    def wiper_rad(self, joint_rad: np.ndarray) -> np.ndarray:
        """The angle the wiper sits at: the joint angle, minus the play taken up by backlash."""
        q = np.asarray(joint_rad, float)
        if self._wiper_rad is None or not np.any(self.backlash_rad):
            self._wiper_rad = q.copy()
            return q
        half = self.backlash_rad / 2
        self._wiper_rad = np.clip(self._wiper_rad, q - half, q + half)
        return self._wiper_rad.copy()

    def counts(self, joint_rad: np.ndarray) -> np.ndarray:
        """Fractional ADC counts (before quantisation and noise) for the joint angles."""
        return (self.wiper_rad(joint_rad) - self.offset_rad) / self.gain_rad_per_count

    def millivolts(self, joint_rad: np.ndarray) -> np.ndarray:
        """Wiper voltages (mV, clipped to the rails) for the firmware-in-the-loop harness."""
        return np.clip(self.counts(joint_rad) * VREF_MV / ADC_FULL_SCALE, 0.0, VREF_MV)


@dataclass
class EncoderModel:
    """The robot's joint encoders: the true angle plus white noise (rad)."""

    noise_rad: float = 2e-5
    seed: int = 0

    def __post_init__(self) -> None:
        self._rng = np.random.default_rng(self.seed)

    def measure(self, joint_rad: np.ndarray) -> np.ndarray:
        q = np.asarray(joint_rad, float)
        return q + self._rng.normal(0.0, self.noise_rad, q.shape) if self.noise_rad else q.copy()
