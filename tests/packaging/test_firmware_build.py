"""Where the firmware build is looked up: $DUMMYARM_FIRMWARE_BUILD first, else the checkout's build/."""

from __future__ import annotations

from pathlib import Path

import pytest
from dummyarm.errors import DummyarmError
from dummyarm.firmware_build import ENV_VAR, checkout_root, firmware_build

REPO = Path(__file__).resolve().parents[2]


def test_an_editable_install_finds_its_checkouts_build(monkeypatch):
    monkeypatch.delenv(ENV_VAR, raising=False)
    assert checkout_root() == REPO
    assert firmware_build().root == REPO / "build"


def test_the_variable_wins_and_a_missing_build_is_one_line_saying_how_to_make_it(monkeypatch, tmp_path):
    monkeypatch.setenv(ENV_VAR, str(tmp_path))
    build = firmware_build()
    assert build.sim == tmp_path / "sim" / "dummyarm-sim"
    assert build.elf("legacy") == tmp_path / "firmware" / "legacy.elf"
    with pytest.raises(DummyarmError) as e:
        build.require("dummyarm", "legacy")
    message = str(e.value)
    assert "\n" not in message and "make firmware sim" in message and ENV_VAR in message
    assert str(build.sim) in message and str(build.elf("legacy")) in message

    (tmp_path / "sim").mkdir()
    (tmp_path / "sim" / "dummyarm-sim").write_bytes(b"")
    (tmp_path / "firmware").mkdir()
    (tmp_path / "firmware" / "dummyarm.elf").write_bytes(b"")
    assert build.missing() is None
    assert "legacy.elf" in build.missing("legacy")
