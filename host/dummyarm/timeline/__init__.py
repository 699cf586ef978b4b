"""The shared time base: the clock, device-clock sync, the stream base class, the sagittal frame S."""
