"""``--figure FILE.svg|.png``: the figures a command draws in the terminal, written to a file.

The command builds one list of panels and gives it to both the terminal
(`flaptui.cli.show_figure`) and the file (`flaptui.figures.save_figure`): the
tests record both and require the same list, then write real files.
"""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

import flaptui.cli as cli
import flaptui.figures as figures
from flaptui.cli import app

runner = CliRunner()

#: Cheap runs of the commands that draw figures (the section model, few speeds).
CHEAP = {
    "modes": ["modes", "great-belt", "--count", "3"],
    "stability": ["stability", "great-belt", "--model", "section", "--speeds", "60:90:5"],
    "plant": ["plant", "great-belt", "--speed", "60"],
    "controller": ["controller", "great-belt", "--design", "section"],
    "robust": ["robust", "great-belt", "--design", "section", "--speeds", "50:60:10"],
    "buffeting": ["buffeting", "great-belt", "--model", "section", "--speeds", "60:80:20"],
}


@pytest.fixture
def recorded(monkeypatch):
    """What the terminal drew and what the file got, without drawing either."""
    seen: dict = {"shown": [], "saved": []}
    monkeypatch.setattr(cli, "show_figure", lambda draw, *args: seen["shown"].append((draw, args)))

    def save(path, panels, *, title=""):
        seen["saved"].append((str(path), list(panels), title))
        return path

    monkeypatch.setattr(figures, "save_figure", save)
    return seen


@pytest.mark.parametrize("command", sorted(CHEAP))
def test_the_file_gets_the_figures_the_terminal_shows(recorded, tmp_path, command):
    target = str(tmp_path / "f.svg")
    result = runner.invoke(app, [*CHEAP[command], "--figure", target])
    assert result.exit_code == 0, result.output
    ((path, panels, title),) = recorded["saved"]
    assert path == target and title.startswith("Great Belt")
    assert panels == recorded["shown"] and panels  # the same list, in the same order
    assert f"wrote {target}" in result.stderr


@pytest.mark.parametrize("mode", [["--no-plot"], ["--json"]])
def test_a_figure_without_terminal_plots(recorded, tmp_path, mode):
    target = str(tmp_path / "f.png")
    result = runner.invoke(app, [*CHEAP["stability"], *mode, "--figure", target])
    assert result.exit_code == 0, result.output
    assert recorded["shown"] == [] and len(recorded["saved"]) == 1
    assert len(recorded["saved"][0][1]) == 4  # root locus, frequency, damping, crossing shape


def test_a_bad_suffix_is_refused_before_any_work(monkeypatch, tmp_path):
    def no_work(*_args, **_kwargs):
        raise AssertionError("the job ran before the figure path was checked")

    monkeypatch.setattr(cli, "run_job", no_work)
    result = runner.invoke(app, ["stability", "great-belt", "--figure", str(tmp_path / "f.pdf")])
    assert result.exit_code == 2, result.output
    assert result.stderr.startswith("error: --figure: ") and ".svg or .png" in result.stderr


def test_faults_double_has_no_figure(monkeypatch, tmp_path):
    monkeypatch.setattr(cli, "run_job", lambda *a, **k: pytest.fail("ran"))
    args = ["faults", "great-belt", "--double", "--figure", str(tmp_path / "f.svg")]
    result = runner.invoke(app, args)
    assert result.exit_code == 2 and "--figure" in result.stderr


@pytest.mark.parametrize("suffix", [".svg", ".png"])
def test_stability_figure_marks_the_critical_speeds(tmp_path, suffix):
    """The acceptance command: great-belt's flutter (77.4 m/s) marked on the figure."""
    target = tmp_path / f"st{suffix}"
    args = ["stability", "great-belt", "--speeds", "70:85:1", "--no-plot", "--figure", str(target)]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    data = target.read_bytes()
    if suffix == ".png":
        assert data.startswith(b"\x89PNG\r\n\x1a\n")
    else:
        text = data.decode()
        assert "<svg" in text and "flutter 77.4 m/s" in text  # the label of its line
