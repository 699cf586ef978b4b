"""The robot side of the bench: FRI and CAN pose streams (`fri/`, `can/`), and the LBR iiwa 7 kinematics."""
