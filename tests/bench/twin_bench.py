"""Speed of the twin: physics + the 1 kHz impedance controller against real time, on one core.

Rows, all timed in this process on the same scene (the dummy grasped, the identification line):
- bare physics: mj_step of the scene with constant torques, the controller's actuators taken out
  of the model (the robot's torque motors only: the baseline the controller adds to);
- physics of the same motion: mj_step of that motors-only scene replaying the joint torques a
  third twin's controller gave in the same round, untimed (the controller's motion, up to the
  implicit integration of its dampers, which the replay steps explicitly);
- physics + controller: the twin's step (eq. 12: its feedback as the model's actuators every
  1 ms, the model terms refreshed from Python at 100 Hz);
- bench over the wire: the same plus the emulated dummy on a pty and FRI over UDP in lock-step,
  read by the host's own links (as `dummyarm twin run` does, without the capture's writer).
The cases run in turns, ROUNDS times CHUNK_S of simulated time each, timed in this thread's CPU
time, and each row keeps its fastest round: on a shared machine, time spent waiting for a core or
a round that another process slowed says nothing about our cost. (The wire row's devices and the
FRI client's reply process run in other threads and processes, so its row is this thread's share.)
The target (issue 14) is physics + controller at most 2x the bare physics, >= 25x real time. The
last lines give the controller's own cost per 1 ms cycle: physics + controller less the physics of
the same motion, against the bare physics' step. `--quick`: one round of 0.1 s (the suite's
smallest size).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable

import mujoco
import numpy as np
from dummyarm import params as hw
from dummyarm.twin import lbr, mjcf
from dummyarm.twin.bench import BenchOptions, EmulatedBench
from dummyarm.twin.sim import Twin

CHUNK_S, ROUNDS = (0.1, 1) if "--quick" in sys.argv[1:] else (1.0, 7)


def _motors_only(twin: Twin) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """The twin's scene without the controller's actuators, in the twin's state now."""
    spec = mujoco.MjSpec.from_string(mjcf.scene(twin.params))
    for actuator in list(spec.actuators):
        if not actuator.name.startswith("tau_"):
            spec.delete(actuator)
    model = spec.compile()
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:], data.eq_active[:] = twin.data.qpos, twin.data.qvel, twin.data.eq_active
    mujoco.mj_forward(model, data)
    return model, data


def _bare(twin: Twin) -> Callable[[], float]:
    model, data = _motors_only(twin)
    steps = round(CHUNK_S / model.opt.timestep)

    def run() -> float:
        t0 = time.thread_time()
        for _ in range(steps):
            mujoco.mj_step(model, data)
        return time.thread_time() - t0

    return run


def _twin(twin: Twin, each: Callable[[Twin], None] | None = None) -> Callable[[], float]:
    twin.start_motion()

    def run() -> float:
        t0 = time.thread_time()
        twin.advance(CHUNK_S, each)
        return time.thread_time() - t0

    return run


def _replay(twin: Twin, recorder: Twin) -> Callable[[], float]:
    model, data = _motors_only(twin)
    n = len(lbr.JOINTS)
    torques: list[np.ndarray] = []
    # the joint torques less gravity, which the motors-only scene's gravcomp adds again
    record = _twin(recorder, lambda t: torques.append(t.data.qfrc_actuator[:n] - t.data.qfrc_gravcomp[:n]))

    def run() -> float:
        record()  # untimed
        t0 = time.thread_time()
        for tau in torques:
            data.ctrl[:] = tau
            mujoco.mj_step(model, data)
        elapsed = time.thread_time() - t0
        torques.clear()
        return elapsed

    return run


def main() -> None:
    params = hw.load()
    bare = Twin(params, speed_fraction=0.4)
    twin = Twin(params, speed_fraction=0.4)
    replayed, recorder = Twin(params, speed_fraction=0.4), Twin(params, speed_fraction=0.4)
    wired = Twin(params, speed_fraction=0.4)
    with EmulatedBench(wired, BenchOptions(robot_link="fri", fri_send_period_ms=10)) as bench:
        bench.dummy.raw_tap = bench.robot.raw_tap = None
        cases = [
            ("bare physics (baseline)", _bare(bare)),
            ("physics + impedance controller", _twin(twin)),
            ("physics of the same motion (replayed torques)", _replay(replayed, recorder)),
            ("bench over the wire (pty + FRI/UDP, lock-step)", _twin(wired, bench.step)),
        ]
        best = [float("inf")] * len(cases)
        for _ in range(ROUNDS):
            for i, (_, run) in enumerate(cases):
                best[i] = min(best[i], run())
    base = best[0]
    same = best[2]
    print(f"{CHUNK_S:g} s simulated at 1 kHz per round, best of {ROUNDS} rounds, one core")
    print(f"{'case':50s} {'CPU s':>8s} {'x real time':>12s} {'cost vs bare':>13s}")
    for (name, _), wall in zip(cases, best, strict=True):
        print(f"{name:50s} {wall:8.3f} {CHUNK_S / wall:12.1f} {wall / base:12.2f}x")
    print(f"physics + controller against the physics of the same motion: {best[1] / same:.2f}x")
    steps = CHUNK_S / twin.model.opt.timestep
    own = best[1] - same
    print(
        f"the controller's own cost: {own / steps * 1e6:.1f} us per cycle, {own / base:.2f}x the bare physics"
    )


if __name__ == "__main__":
    main()
