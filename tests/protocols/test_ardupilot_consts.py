"""protocols.ardupilot's Rover mode numbers are the ardupilotmega dialect's ROVER_MODE_* values."""

import os

os.environ.setdefault("MAVLINK20", "1")

from pymavlink.dialects.v20 import ardupilotmega as apm  # noqa: E402

from protocols.ardupilot import ROVER_MODE_NAMES, ROVER_MODES  # noqa: E402


def test_rover_modes_match_the_dialect():
    for name, number in ROVER_MODES.items():
        dialect_name = "ROVER_MODE_" + ("INITIALIZING" if name == "INITIALISING" else name)
        assert getattr(apm, dialect_name) == number, name
    assert {v: k for k, v in ROVER_MODES.items()} == ROVER_MODE_NAMES
    assert len(ROVER_MODE_NAMES) == len(ROVER_MODES)
