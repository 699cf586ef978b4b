"""The FRI side of the robot: schema, messages, the client and its reply process, the emulated controller."""
