"""Counts to joint angles: calibration files, the EEPROM table, the guided multi-point fit."""

from dummyarm.dummy.calibration.model import (
    Calibration,
    JointCalibration,
    default_path,
    fit_joint,
    from_eeprom,
    load,
    nominal,
    resolve,
    save,
)

__all__ = [
    "Calibration",
    "JointCalibration",
    "default_path",
    "fit_joint",
    "from_eeprom",
    "load",
    "nominal",
    "resolve",
    "save",
]
