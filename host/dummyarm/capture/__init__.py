"""Bench capture: a session directory (session.mcap, meta.json, session.rrd) from the dummy and
the robot, replay of its raw data through the same decoders, and export for MATLAB and pandas.

`record()` is the engine (the twin calls it with its emulated devices); `dummyarm.session`
holds the format and reads a session back. docs/capture.md describes the format.
"""
