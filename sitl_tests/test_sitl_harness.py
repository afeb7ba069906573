"""The harness itself: a launch that exits silently is retried, and gives up with the reason."""

from __future__ import annotations

import shlex
from pathlib import Path

import pytest

from sitl_harness import HomeLocation, SitlError, SitlInstance, free_instance_indices

HOME = HomeLocation(41.1155, 14.1781, 50.0, 90.0)


def _script(path: Path, body: str) -> Path:
    path.write_text("#!/bin/sh\n" + body + "\n", encoding="utf-8")
    path.chmod(0o755)
    return path


def test_a_binary_that_always_exits_silently_is_relaunched_then_reported(tmp_path: Path) -> None:
    count = tmp_path / "launches"
    fake = _script(tmp_path / "arduplane", f"echo x >> {shlex.quote(str(count))}; exit 0")
    instance = SitlInstance(fake, free_instance_indices(1)[0], 1, HOME, tmp_path)
    with pytest.raises(SitlError, match="did not come up") as failure:
        instance.start(heartbeat_timeout_s=5.0, attempts=2)
    assert "exited during start-up" in str(failure.value)
    assert count.read_text().count("x") == 2
    assert instance.process is None and instance.control is None


def test_a_silent_exit_at_start_up_is_survived_by_a_relaunch(
    arduplane: Path, tmp_path: Path
) -> None:
    # The first launch exits at once (as about 1 launch in 60 does); the second is the real one.
    marker = tmp_path / "first-launch-done"
    wrapper = _script(
        tmp_path / "flaky-arduplane",
        f"if [ ! -e {shlex.quote(str(marker))} ]; then touch {shlex.quote(str(marker))}; exit 0; fi\n"
        f'exec {shlex.quote(str(arduplane))} "$@"',
    )
    instance = SitlInstance(wrapper, free_instance_indices(1)[0], 9, HOME, tmp_path)
    try:
        instance.start(heartbeat_timeout_s=20.0, attempts=3)
        assert instance.launches == 2
        assert instance.control is not None
        assert instance.control.wait_heartbeat(source_system=9, timeout_s=5.0) is not None
    finally:
        instance.stop()
    assert instance.process is None
