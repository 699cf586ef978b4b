"""A recorded session on disk: session.mcap's schemas and reader, meta.json, the applied calibration.

Capture writes these files (`dummyarm.capture.writer`); estimate, export, replay, reproduce and
the twin read them back with `reader`, below all of them, so none imports another to read one.
"""
