"""The dummy arm's side of the bench: its serial protocol, links, emulator and calibration."""
