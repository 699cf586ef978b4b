"""The CAN side of the robot: frames and DBC files, the python-can stream, the emulated PiPER."""
