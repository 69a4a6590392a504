"""Publication figures (`flaptui.figures`): every terminal plot as SVG and PNG.

The results drawn are real: every job runs once for this module on the bundled
Great Belt at coarse settings (`core.jobs.run_job`, about 10 s), the design
study's result is a small one of the shape `core.study` returns.
"""

from __future__ import annotations

import inspect
import subprocess
import sys
import xml.etree.ElementTree as ET
from contextlib import contextmanager
from pathlib import Path

import pytest

from core.errors import InputError
from core.jobs import StabilityRequest, run_job
from core.session import load_session
from flaptui import (
    assessment_plots,
    buffeting_plots,
    envelope_plots,
    figures,
    operation_plots,
    plots,
)

ROOT = Path(__file__).parents[1]
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"

#: Coarse settings: each job in about a second.
COARSE = [
    "bridge.element_length=130",
    "analysis.aero_modes=6",
    "analysis.speeds=40:100:4",
    "flaps.count=3",
    "control.speeds=50:80:15",
    "control.layout_counts=[3,5]",
    "control.layout_design=diagonal",
    "control.target_gamma=30",
    "simulation.speeds=[61]",
    "simulation.duration=4",
    "simulation.time_step=0.1",
    "simulation.design=diagonal",
    "buffeting.model=section",
    "buffeting.speeds=60:90:30",
    "buffeting.closed_loop=true",
    "buffeting.design=diagonal",
    "control.schedule.speeds=64,72,80",
    "envelope.speeds=64,72,80",
    "storm.start_speed=60",
    "storm.end_speed=70",
    "storm.ramp_s=20",
]

JOBS = (
    "modes",
    "plant",
    "robust",
    "controller",
    "layout",
    "simulation",
    "margins",
    "faults",
    "buffeting",
    "schedule",
    "storm",
    "envelope",
)


def study_result(numeric: bool = True) -> dict:
    """A design study of three points, the last without a target speed (`core.study`)."""
    key = "control.gamma_factor" if numeric else "control.design"
    values = [1.1, 1.5, 2.0] if numeric else ["fe", "diagonal", "section"]
    points = [
        {"params": {key: v}, "target_speed": s, "status": "ok"}
        for v, s in zip(values, (63.2, 61.7, None), strict=True)
    ]
    return {"varied": [key], "points": points, "settings": {"target_gamma": 6.0}}


@pytest.fixture(scope="module")
def results() -> dict[str, dict]:
    session = load_session("great-belt", COARSE)[0]
    data = {job: run_job(job, session).to_dict() for job in JOBS}
    data["stability"] = run_job("stability", session, StabilityRequest(cross_check=False))
    data["stability"] = data["stability"].to_dict()
    return data


def panels_of(results: dict) -> dict[str, list[figures.Panel]]:
    """Every figure the CLI and the app draw, by the result it comes from."""
    r = results
    run = r["simulation"]["runs"][0]
    return {
        "modes": [(plots.mode_shapes, (r["modes"], [1, 2]))],
        "stability": [
            (plots.root_locus, (r["stability"],)),
            (plots.frequency_vs_speed, (r["stability"],)),
            (plots.damping_vs_speed, (r["stability"],)),
            (plots.crossing_shape, (r["stability"], 0)),
        ],
        "plant": [(plots.plant_poles, (r["plant"],)), (plots.plant_response, (r["plant"],))],
        "robust": [(plots.robustness, ([r["robust"]],))],
        "controller": [
            (plots.magnitude_map, (r["controller"],)),
            (plots.controller_entries, (r["controller"],)),
        ],
        "layout": [(plots.layout, (r["layout"],))],
        "simulation": [
            (plots.time_histories, (run, "pitch_mid_deg")),
            (plots.time_histories, (run, "heave_mid")),
            (plots.flap_histories, (run,)),
        ],
        "study": [
            (plots.study_targets, (study_result(),)),
            (plots.study_targets, (study_result(numeric=False),)),
        ],
        "margins": [
            (assessment_plots.margins, (r["margins"], "delay")),
            (assessment_plots.margins, (r["margins"], "disk")),
        ],
        "faults": [(assessment_plots.faults, (r["faults"],))],
        "buffeting": [
            (buffeting_plots.rms_vs_speed, (r["buffeting"], "pitch")),
            (buffeting_plots.rms_vs_speed, (r["buffeting"], "heave")),
            (buffeting_plots.response_spectra, (r["buffeting"], 0, "pitch")),
            (buffeting_plots.flap_demand, (r["buffeting"],)),
            (buffeting_plots.rms_along_span, (r["buffeting"], 0)),
        ],
        "schedule": [(operation_plots.schedule, (r["schedule"],))],
        "storm": [
            (operation_plots.storm, (r["storm"], "both")),
            (operation_plots.storm, (r["storm"], "closed")),
        ],
        "envelope": [(envelope_plots.envelope, (r["envelope"],))],
    }


def draw_functions() -> set:
    """Every draw function of the plotting layer: a public function whose first argument
    is ``plt`` (but `plots.figure`, which calls them)."""
    found = set()
    for module in (plots, assessment_plots, buffeting_plots, operation_plots, envelope_plots):
        for name, function in inspect.getmembers(module, inspect.isfunction):
            if function.__module__ != module.__name__ or name.startswith("_") or name == "figure":
                continue
            parameters = list(inspect.signature(function).parameters)
            if parameters[:1] == ["plt"]:
                found.add(function)
    return found


def svg_root(text: str) -> ET.Element:
    return ET.fromstring(text)


def svg_words(text: str) -> str:
    """All the text of an SVG (matplotlib writes text as <text>, `svg.fonttype` none)."""
    texts = (e for e in svg_root(text).iter() if e.tag.rsplit("}", 1)[-1] == "text")
    return " ".join("".join(e.itertext()) for e in texts)


def test_every_draw_function_is_drawn_here(results):
    drawn = {draw for panels in panels_of(results).values() for draw, _ in panels}
    assert draw_functions() - drawn == set()


def test_every_figure_renders_as_svg_with_its_labels(results):
    for kind, panels in panels_of(results).items():
        text = figures.svg_text(panels, title=f"Great Belt: {kind}")
        assert text.startswith("<svg"), kind
        words = svg_words(text)
        assert f"Great Belt: {kind}" in words
        for draw, args in panels:
            with figures_axes([(draw, args)]) as ax:
                assert ax.get_title() in words
                if ax.get_title().endswith("no data"):  # (the section model has no span)
                    continue
                assert ax.get_xlabel() and ax.get_xlabel() in words, (kind, draw.__name__)
                assert ax.get_ylabel() and ax.get_ylabel() in words, (kind, draw.__name__)


@contextmanager
def figures_axes(panels):
    """The matplotlib axes of a one-panel figure."""
    figure = figures.figure_of(panels)
    try:
        yield figure.axes[0]
    finally:
        figure.clear()


def test_critical_speeds_are_lines_at_their_speed_with_their_words(results):
    stability = results["stability"]
    critical = stability["critical"]
    assert [c["kind"] for c in critical][:1] == ["flutter"]
    for draw in (plots.damping_vs_speed, plots.frequency_vs_speed):
        with figures_axes([(draw, (stability,))]) as ax:
            vertical = [
                line.get_xdata()[0]
                for line in ax.get_lines()
                if len(set(line.get_xdata())) == 1 and line.get_linestyle() == "--"
            ]
            texts = {t.get_text(): t.xy for t in ax.texts}
            low, high = ax.get_xlim()
            for c in critical:
                assert any(abs(x - c["speed"]) < 1e-9 for x in vertical), (c, vertical)
                words = f"{c['kind']} {c['speed']:.1f} m/s"
                assert words in texts and abs(texts[words][0] - c["speed"]) < 1e-9
                assert low <= c["speed"] <= high
            # the legend: one entry per branch drawn, by its label's first word
            legend = [t.get_text() for t in ax.get_legend().get_texts()]
            assert legend and all(" " not in entry for entry in legend)
    text = figures.svg_text([(plots.damping_vs_speed, (stability,))])
    assert f"flutter {critical[0]['speed']:.1f} m/s" in svg_words(text)
    assert "wind speed (m/s)" in svg_words(text) and "damping ratio" in svg_words(text)


def test_log_axes_hold_their_data(results):
    """plotext takes log-axis limits as powers of ten: the figure raises them back."""
    robust = results["robust"]
    gammas = [g for g in robust["gamma"] if g is not None]
    with figures_axes([(plots.robustness, ([robust],))]) as ax:
        assert ax.get_yscale() == "log"
        low, high = ax.get_ylim()
        assert low < min(gammas) and max(gammas) < high < 10 * max(gammas)
    with figures_axes([(plots.plant_response, (results["plant"],))]) as ax:
        assert ax.get_xscale() == "log" and ax.get_yscale() == "log"


def test_the_right_axis_of_the_storm(results):
    with figures_axes([(operation_plots.storm, (results["storm"], "both"))]) as ax:
        twin = [a for a in ax.figure.axes if a is not ax]
        assert len(twin) == 1 and twin[0].get_ylabel() == "mean wind (m/s)"
        low, high = twin[0].get_ylim()
        assert low < 60.0 + 1e-6 and high > 70.0 - 1e-6  # the ramp 60 to 70 m/s
        colours = [line.get_color() for a in ax.figure.axes for line in a.get_lines()]
        series = [c for c in colours if c.startswith("C")]
        assert len(series) == len(set(series))  # no two series share a colour


def test_save_svg_and_png(results, tmp_path):
    panels = panels_of(results)["stability"]
    svg = figures.save_figure(tmp_path / "st.svg", panels, title="stability")
    assert svg == tmp_path / "st.svg"
    text = svg.read_text(encoding="utf-8")
    assert text.startswith("<?xml")
    root = svg_root(text)
    assert root.tag.endswith("svg")
    assert "flutter" in svg_words(text) and "real part (1/s)" in svg_words(text)
    png = figures.save_figure(tmp_path / "st.PNG", panels[:1])
    data = png.read_bytes()
    assert data.startswith(PNG_SIGNATURE)
    # the image's size: the width of a page, one panel high
    width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    assert (width, height) == (
        round(figures.WIDTH_IN * figures.PNG_DPI),
        round(figures.PANEL_HEIGHT_IN * figures.PNG_DPI),
    )
    assert not list(tmp_path.glob(".*.tmp"))  # atomic: no temporary file left


@pytest.mark.parametrize("name", ["st.pdf", "st", "st.svg.txt"])
def test_a_bad_suffix_is_an_input_error(results, tmp_path, name):
    with pytest.raises(InputError) as caught:
        figures.save_figure(tmp_path / name, panels_of(results)["modes"])
    assert caught.value.paths == ["figure"]
    assert "must end in .svg or .png" in str(caught.value)
    assert not (tmp_path / name).exists()


def test_no_panel_is_an_input_error(tmp_path):
    with pytest.raises(InputError, match="figure"):
        figures.save_figure(tmp_path / "x.svg", [])


def test_ids_are_unique_across_figures(results):
    """Two figures inline in one page never share an id."""
    first = figures.svg_text(panels_of(results)["modes"])
    second = figures.svg_text(panels_of(results)["robust"])
    ids = [e.get("id") for text in (first, second) for e in svg_root(text).iter() if e.get("id")]
    assert ids and len(ids) == len(set(ids))
    assert "<!DOCTYPE" not in first and "<metadata" not in first and "src=" not in first


def test_text_is_shown_as_it_is():
    """A label with dollars (mathematics to matplotlib) or a leading underscore is kept."""

    def draw(plt, label):
        plots._series(plt, [1.0, 2.0], [1.0, 2.0], label)
        plots._title(plt, label)
        plt.xlabel("x ($)")
        plt.ylabel("y")

    text = figures.svg_text([(draw, ("$a$ and _b_",))])
    assert "$a$ and _b_" in svg_words(text)
    assert "x ($)" in svg_words(text)


def test_an_empty_figure_says_no_data():
    text = figures.svg_text([(plots.robustness, ([],))])
    assert "no data" in svg_words(text)


def test_unknown_plotext_options_are_refused():
    def draw(plt):
        plt.plot([1, 2], [1, 2], sparkle=True)

    with pytest.raises(TypeError, match="sparkle"):
        figures.svg_text([(draw, ())])


def test_importing_figures_loads_no_matplotlib():
    code = "import sys, flaptui.figures; print('matplotlib' in sys.modules)"
    result = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
    )
    assert result.stdout.strip() == "False"


def test_panel_title_needs_no_matplotlib(results):
    assert figures.panel_title((plots.damping_vs_speed, (results["stability"],))) == (
        "Damping ratio against wind speed (unstable below zero)"
    )
