"""End to end: the real app in tmux, driven with keys, read off the screen."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[2]

pytestmark = pytest.mark.skipif(shutil.which("tmux") is None, reason="tmux not installed")


def tmux(*args: str) -> str:
    return subprocess.run(["tmux", *args], check=True, capture_output=True, text=True).stdout


def test_stability_from_the_command_palette(tmp_path):
    name = f"flaptui-{uuid.uuid4().hex[:8]}"
    env = (
        f"XDG_CONFIG_HOME={tmp_path}/config XDG_CACHE_HOME={tmp_path}/cache "
        f"OPENBLAS_NUM_THREADS=1 TERM=xterm-256color"
    )
    command = f"cd {ROOT} && {env} {sys.executable} -m flaptui tui sessions/great-belt.json"
    tmux("new-session", "-d", "-s", name, "-x", "120", "-y", "40", command)
    try:
        screen = wait_for(name, "Great Belt East Bridge", 30)
        assert "Parameters" in screen
        tmux("send-keys", "-t", name, "C-p")
        wait_for(name, "Search for commands", 10, fallback=1.0)
        tmux("send-keys", "-t", name, "-l", "Run stability")
        time.sleep(1.0)
        tmux("send-keys", "-t", name, "Enter")
        screen = wait_for(name, r"flutter \d+\.\d m/s", 90)
        speed = float(re.search(r"flutter (\d+\.\d) m/s", screen).group(1))
        assert 76 <= speed <= 90
    finally:
        subprocess.run(["tmux", "kill-session", "-t", name], check=False)


def coarse_session(tmp_path: Path) -> Path:
    """The Great Belt with a coarse mesh and few speeds: its stability takes seconds."""
    data = json.loads((ROOT / "sessions" / "great-belt.json").read_text())
    data["bridge"]["element_length"] = 130.0
    data["analysis"] = {"aero_modes": 6, "speeds": {"start": 40.0, "stop": 100.0, "step": 4.0}}
    data["control"] = {"layout_counts": [5, 11]}  # at most the 13 main-span elements
    path = tmp_path / "coarse.json"
    path.write_text(json.dumps(data))
    return path


def test_stability_at_80x24_shows_the_x_axis_and_the_footer_save(tmp_path):
    name = f"flaptui-{uuid.uuid4().hex[:8]}"
    env = (
        f"XDG_CONFIG_HOME={tmp_path}/config XDG_CACHE_HOME={tmp_path}/cache "
        f"OPENBLAS_NUM_THREADS=1 TERM=xterm-256color NO_COLOR=1"
    )
    session = coarse_session(tmp_path)
    command = f"cd {ROOT} && {env} {sys.executable} -m flaptui tui {session}"
    tmux("new-session", "-d", "-s", name, "-x", "80", "-y", "24", command)
    try:
        screen = wait_for(name, r"element_length .* 130", 30)  # the coarse session, open
        footer = screen.rstrip("\n").splitlines()[-1]
        assert "Save" in footer and "Help" in footer, footer
        tmux("send-keys", "-t", name, "F6")
        screen = wait_for(name, r"stability analysis done", 90)
        lines = screen.rstrip("\n").splitlines()
        assert len(lines) == 24
        # The root locus, whole: its frame's lower edge, tick labels and axis label.
        assert "real part (1/s)" in screen, screen
        assert any("└" in line and "┬" in line for line in lines), screen
        assert "Save" in lines[-1] and "Help" in lines[-1], screen
        assert re.search(r"flutter \d+\.\d m/s", screen), screen
    finally:
        subprocess.run(["tmux", "kill-session", "-t", name], check=False)


def wait_for(session: str, pattern: str, timeout: float, fallback: float | None = None) -> str:
    deadline = time.monotonic() + timeout
    screen = ""
    while time.monotonic() < deadline:
        screen = tmux("capture-pane", "-p", "-t", session)
        if re.search(pattern, screen):
            return screen
        time.sleep(0.3)
    if fallback is not None:  # the prompt text differs between Textual versions
        return screen
    raise AssertionError(f"{pattern!r} not on screen after {timeout} s:\n{screen}")


_ = os
