"""The twin's counterpart of robot/sunrise's hold application, for `twin serve` and `identify --twin`.

The Sunrise application holds the grasp in Cartesian impedance with an FRI joint-position
overlay (docs/identify.md). Here, every 1 ms cycle:

- the interpolator's joints are the held grasp joints (what an FRI client is sent as ipo);
- once commanding is active, the client's absolute joint command becomes the impedance set
  point FK(q), the robot's own forward kinematics, reached no faster than the speed limit
  (2.5 % of each joint's maximum): the set point's joints move towards the command along the
  joint-space chord, one scale for every joint, so a set point that lags catches up without
  bending the path;
- an active patient's torque (`ActivePatient`) ramps in from the first COMMANDING_ACTIVE cycle,
  the lift's start;
- the force at the grasp is J#^T tau_ext (eq. 6) of FRI's external torque, as the controller
  estimates it; `end_reason()` names the first of the application's ends: commanding aborted
  (connection quality POOR) or that force above its limit (Sunrise's breakWhen).

`twin serve --motion hold` (paced on the wall clock) and `dummyarm identify --twin` (lock-step,
in-process) both run this; they differ only in how the simulation is paced and how it ends.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from dummyarm.robot import lbr_application
from dummyarm.robot.fri.messages import SessionState
from dummyarm.twin import lbr
from dummyarm.twin.patient import ActivePatient
from dummyarm.twin.setpoint import Setpoint, application_box
from dummyarm.twin.sim import Twin

# protobuf's enum wrapper resolves a name on every access, and this runs every 1 ms cycle
_COMMANDING_ACTIVE = int(SessionState.COMMANDING_ACTIVE)


class HoldApplication:
    """The hold with a joint overlay on `bench` (an EmulatedBench over FRI), from its twin's pose now."""

    def __init__(
        self,
        bench: Any,
        speed_fraction: float = lbr_application.SPEED_FRACTION,
        force_limit_n: float | None = lbr_application.GRASP_FORCE_LIMIT_N,
        patient: ActivePatient | None = None,
        workspace_y_mm: float = lbr_application.WORKSPACE_Y_MM,
    ) -> None:
        """`workspace_y_mm`: the application's workspace out of S (WORKSPACE_Y_SWEEP_MM where the
        operator set its process data for `identify --3d`'s sweep)."""
        self.bench, self.twin = bench, bench.twin
        self.hold_q = self.twin.robot_q  # the interpolator's position: the grasp, held
        # the application's Cartesian workspace, about the grasp where the hold begins (in S,
        # which an abducted arm turns away from the world's axes)
        lo, hi, frame = application_box(*self.twin.controller.grasp_pose(self.hold_q), y_mm=workspace_y_mm)
        self.twin.controller.set_workspace(lo, hi, frame)
        # the application's stiffness is in its tool frame (y normal to S): S's axes, wherever the
        # subject is seated. World axes would make a turned seat's psi (about S's normal, compliant)
        # partly a turn about the stiff x: the torque twisted the ring about the forearm, and with
        # the elbow straight the humerus rolled against the pronation (docs/identify.md)
        self.twin.controller.set_stiffness_frame(frame[1])
        self.setpoint_q = self.hold_q.copy()
        self.rate_limit_rad_s = speed_fraction * np.asarray(lbr_application.MAX_SPEED_RAD_S)
        self.force_limit_n = force_limit_n
        self.patient = patient
        self.lift_start_s: float | None = None
        bench.ipo_hold_rad = self.hold_q

    def step(self, twin: Twin) -> None:
        """One controller cycle, before the devices step: the lift's start, the patient, the set point."""
        active = self.bench.fri.session_state == _COMMANDING_ACTIVE
        if active and self.lift_start_s is None:
            self.lift_start_s = twin.time_s
        if self.patient is not None:
            t_lift = None if self.lift_start_s is None else twin.time_s - self.lift_start_s
            self.patient.apply(twin, t_lift)
        commanded = self.bench.commanded_q
        target = commanded if active and commanded is not None else self.hold_q
        step = target - self.setpoint_q
        over = float((np.abs(step) / (self.rate_limit_rad_s * twin.model.opt.timestep)).max())
        if over > 1.0:
            step = step / over
        if step.any():
            self.setpoint_q = self.setpoint_q + step
            twin.hold = Setpoint(*twin.controller.grasp_pose(self.setpoint_q))

    def grasp_force_n(self) -> float:
        """The force's magnitude at the grasp (N) that FRI's external torque amounts to."""
        d, n = self.twin.data, len(lbr.JOINTS)
        tau_ext = d.qfrc_constraint[:n] + d.qfrc_applied[:n]
        return float(np.linalg.norm(self.twin.controller.grasp_force_n(tau_ext)[:3]))

    def end_reason(self) -> str | None:
        """Why the application ends its hold now, or None while it goes on."""
        from dummyarm.robot.fri.emulator import COMMANDING

        if self.bench.fri.session_state not in COMMANDING:
            return "commanding aborted (FRI connection quality POOR: the client stopped answering)"
        if self.force_limit_n is not None:
            force_n = self.grasp_force_n()
            if force_n > self.force_limit_n:
                return f"force at the grasp {force_n:.1f} N above {self.force_limit_n:g} N"
        return None
