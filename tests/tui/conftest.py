"""The app's tests: state and recovery files inside each test's temporary folder, and
a copy of the Great Belt session to open (`session_file`, which a module may replace)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from core.session import bundled_path


@pytest.fixture(autouse=True)
def private_dirs(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "config"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    return tmp_path


@pytest.fixture
def session_file(tmp_path) -> Path:
    """A copy of the bundled Great Belt session, to open and save."""
    target = tmp_path / "gb.json"
    shutil.copy(bundled_path("great-belt"), target)
    return target
