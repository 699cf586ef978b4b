"""The dummy's links: `serial` (a real or emulated device on a serial port) and `file` (a capture).

Both decode through dummyarm.dummy.protocol and deliver dummy.link.DummySample; open them by name
with dummyarm.dummy.link.open_dummy("serial", port=...) or open_dummy("file", path=...).
"""
