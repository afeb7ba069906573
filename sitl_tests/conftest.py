"""Fixtures for the tests against ArduPlane SITL.

They run only when ARDUPILOT_SITL names an executable ArduPlane SITL binary; otherwise every test
that needs it is skipped with the reason (shown by ``-ra`` in the summary). The project neither
ships nor builds that binary.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def arduplane() -> Path:
    """Path of the ArduPlane SITL binary, or skip with the reason."""
    value = os.environ.get("ARDUPILOT_SITL", "").strip()
    if not value:
        pytest.skip(
            "ARDUPILOT_SITL is not set: point it at an ArduPlane SITL binary (arduplane) "
            "to run the SITL tests"
        )
    path = Path(value).expanduser()
    if not path.is_file() or not os.access(path, os.X_OK):
        pytest.skip(f"ARDUPILOT_SITL={value!r} is not an executable file")
    defaults = os.environ.get("ARDUPILOT_SITL_DEFAULTS", "").strip()
    if defaults and not defaults.startswith("@") and not Path(defaults).is_file():
        pytest.skip(f"ARDUPILOT_SITL_DEFAULTS={defaults!r} is not a file")
    return path.resolve()
