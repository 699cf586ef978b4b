"""The dummy's link: `serial` (a real or emulated device on a serial port).

It decodes through dummyarm.dummy.protocol and delivers dummy.link.DummySample; open it by name
with dummyarm.dummy.link.open_dummy("serial", port=...).
"""
