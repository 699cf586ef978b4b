"""Opening the dummy's serial port, with a message a lab user can act on when it fails."""

from __future__ import annotations

import errno

import serial

try:
    from termios import error as TermiosError
except ImportError:  # Windows has no termios; pyserial raises OSErrors there
    TermiosError = OSError

from dummyarm.dummy import firmware_constants as fw
from dummyarm.errors import DummyarmError

BAUD = fw.BOARD_BAUD


def open_port(port: str, baudrate: int = BAUD, timeout_s: float = 0.05) -> serial.Serial:
    """Open `port` exclusively, or raise DummyarmError saying what to do about it."""
    try:
        return serial.Serial(port, baudrate, timeout=timeout_s, exclusive=True)
    except serial.SerialException as e:
        code = e.errno
        if code == errno.ENOENT:
            hint = "no such port: check the cable and the name (python -m serial.tools.list_ports lists them)"
        elif code == errno.EACCES:
            hint = (
                "permission denied: add yourself to the dialout group "
                "(sudo usermod -aG dialout $USER), then log out and in again"
            )
        elif code in (errno.EBUSY, errno.EAGAIN):
            hint = "the port is busy: close the other program using it (a serial monitor, ModemManager)"
        else:
            hint = str(e)
        raise DummyarmError(f"cannot open {port}: {hint}") from None
    except (OSError, ValueError, TermiosError) as e:
        # TermiosError: the port vanished between open() and setting its line (a cable pulled
        # mid-open); escaping, it would end the reconnecting reader thread for good.
        raise DummyarmError(f"cannot open {port}: {e}") from None
