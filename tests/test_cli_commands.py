"""The command line lists its commands explicitly: a broken or renamed command module is an error
at start-up, never a command that quietly vanishes from ``clotho-mission``."""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

import pytest

import clotho_mission.cli
from clotho_mission.cli import main

CLI_DIR = Path(clotho_mission.cli.__file__).parent


def test_every_command_module_is_listed():
    on_disk = {path.stem for path in CLI_DIR.glob("*_cmd.py")}
    listed = {module.__name__.rsplit(".", 1)[-1] for module in main.COMMAND_MODULES}
    assert listed == on_disk


def test_a_command_module_that_cannot_be_imported_is_an_error(monkeypatch):
    # what a renamed or deleted module looks like to the import system: ModuleNotFoundError
    # naming exactly that module (the case the old loop skipped as "command not built yet")
    monkeypatch.setitem(sys.modules, "clotho_mission.cli.export_cmd", None)
    monkeypatch.delattr(clotho_mission.cli, "export_cmd", raising=False)
    monkeypatch.delitem(sys.modules, "clotho_mission.cli.main")
    with pytest.raises(ModuleNotFoundError) as info:
        importlib.import_module("clotho_mission.cli.main")
    assert info.value.name == "clotho_mission.cli.export_cmd"


def test_help_lists_every_command(capsys):
    with pytest.raises(SystemExit) as info:
        main.main(["--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    for module in main.COMMAND_MODULES:
        name = module.__name__.rsplit(".", 1)[-1].removesuffix("_cmd")
        assert name in out
