"""The 50 sensor channels of the paper's set-up (§V-B, docs/methods.md §1), named once."""

from __future__ import annotations

__all__ = ["EEG_SITES", "PAPER_CHANNELS", "PAPER_UNITS"]

EEG_SITES = ("AF3", "F7", "F3", "FC5", "T7", "P7", "O1", "O2", "P8", "T8", "FC6", "F4", "F8",
             "AF4")

_MYO = (
    tuple(f"Myo.emg{i}" for i in range(8))
    + ("Myo.roll", "Myo.pitch", "Myo.yaw")
    + ("Myo.acceleration_x", "Myo.acceleration_y", "Myo.acceleration_z")
    + ("Myo.gyro_x", "Myo.gyro_y", "Myo.gyro_z")
)
_KINECT = (
    ("Kinect.face_pitch", "Kinect.face_yaw", "Kinect.face_roll")
    + ("Kinect.leftHand_x", "Kinect.leftHand_y", "Kinect.leftHand_z")
    + ("Kinect.rightHand_x", "Kinect.rightHand_y", "Kinect.rightHand_z")
    + ("Kinect.lean_x", "Kinect.lean_y", "Kinect.audioConfidence")
)
_EPOC = (
    tuple(f"Epoc.{site}" for site in EEG_SITES)
    + ("Epoc.gyro_x", "Epoc.gyro_y")
    + ("Epoc.engagement", "Epoc.frustration", "Epoc.meditation", "Epoc.excitement",
       "Epoc.valence")
)

PAPER_CHANNELS: tuple[str, ...] = _MYO + _KINECT + _EPOC

_UNIT_BY_PREFIX = {
    "Myo.emg": "a.u.",
    "Myo.roll": "rad", "Myo.pitch": "rad", "Myo.yaw": "rad",
    "Myo.acceleration": "g",
    "Myo.gyro": "deg/s",
    "Kinect.face": "deg",
    "Kinect.leftHand": "m", "Kinect.rightHand": "m",
    "Kinect.lean": "a.u.",
    "Kinect.audioConfidence": "1",
    "Epoc.gyro": "a.u.",
}


def _unit(name: str) -> str:
    for prefix, unit in _UNIT_BY_PREFIX.items():
        if name.startswith(prefix):
            return unit
    if name.split(".")[1] in EEG_SITES:
        return "uV"
    return "1"  # EmoState scores lie in [0, 1]


PAPER_UNITS: tuple[str, ...] = tuple(_unit(c) for c in PAPER_CHANNELS)
assert len(PAPER_CHANNELS) == 50, "the paper's set-up has 50 channels"
