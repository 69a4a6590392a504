"""The design-review document as HTML and as Markdown with figure files (`flaptui.report`).

The session holds real results: modes, stability and a robust design of the
bundled Great Belt at coarse settings (a few seconds), stored as `flaptui`
stores them (`core.review.result_record`).
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from html.parser import HTMLParser
from pathlib import Path

import pytest

from core.errors import InputError
from core.jobs import StabilityRequest, run_job
from core.review import result_record
from core.session import load_session, validate
from flaptui import report

COARSE = [
    "bridge.element_length=130",
    "analysis.aero_modes=6",
    "analysis.speeds=40:100:4",
    "flaps.count=3",
    "control.speeds=50:80:15",
    "control.layout_counts=[3,5]",
]

#: A name that would inject HTML, a Markdown image that loads a file, and a link.
HOSTILE = "GB <script>alert(1)</script> ![x](http://evil.example/x.png) [l](http://a.example)"


@pytest.fixture(scope="module")
def session():
    base, _ = load_session("great-belt", COARSE)
    data = base.to_dict()
    data["name"] = HOSTILE
    data["results"] = {
        "modes": run_job("modes", base).to_dict(),
        "stability": run_job("stability", base, StabilityRequest(cross_check=False)).to_dict(),
        "robust": run_job("robust", base).to_dict(),
    }
    data["results"] = {k: result_record(base, k, v) for k, v in data["results"].items()}
    return validate(data)


@pytest.fixture(scope="module")
def blocks(session):
    return report.build_report(session, "gb.json")


class Page(HTMLParser):
    """The elements of a page: start tags with their attributes, in order, and the text
    outside any <svg> and inside <pre> and <table>."""

    def __init__(self, text: str) -> None:
        super().__init__()
        self.tags: list[tuple[str, dict[str, str | None]]] = []
        self.open: list[str] = []
        self.text: list[str] = []
        self.pre_tables = 0  # a table started inside a <pre>
        self.svg_text: list[str] = []
        self.feed(text)

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))
        if tag == "table" and "pre" in self.open:
            self.pre_tables += 1
        self.open.append(tag)

    def handle_endtag(self, tag):
        if tag in self.open:
            while self.open.pop() != tag:
                pass

    def handle_data(self, data):
        (self.svg_text if "svg" in self.open else self.text).append(data)

    def count(self, tag: str) -> int:
        return sum(1 for t, _ in self.tags if t == tag)


def figure_blocks(blocks) -> list[report.Block]:
    return [b for b in blocks if b.panel is not None]


def test_html_has_tables_inline_svg_and_no_preformatted_figures(session, blocks):
    page_text = report.to_html(blocks)
    page = Page(page_text)
    assert page_text.startswith("<!DOCTYPE html>")
    # the parameters, the modes, the critical speeds, the robust design
    assert page.count("table") >= 4 and page.count("th") > 10
    assert page.pre_tables == 0
    figures = figure_blocks(blocks)
    assert len(figures) == 3  # mode shapes, damping against speed, robustness
    assert page.count("svg") == len(figures) == page.count("figure")
    assert "| --- |" not in page_text  # every Markdown table rendered
    text = " ".join(page.text)
    critical = session.results["stability"]["data"]["critical"]
    for c in critical:
        words = f"{c['kind']} {c['speed']:.1f} m/s"
        assert words in text  # the paragraph
        assert words in " ".join(page.svg_text)  # the figure's label


def test_html_loads_nothing_from_elsewhere(blocks):
    page_text = report.to_html(blocks)
    page = Page(page_text)
    for tag, attrs in page.tags:
        assert tag not in ("script", "img", "link", "iframe", "object", "a"), tag
        assert "src" not in attrs, (tag, attrs)
        href = attrs.get("href") or attrs.get("xlink:href")
        assert href is None or href.startswith("#"), (tag, attrs)
    assert not re.search(r"url\((?!#)", page_text)
    assert "<script>" not in page_text and "&lt;script&gt;" in page_text
    assert "@import" not in page_text


def test_ids_are_unique_in_the_page(blocks):
    page = Page(report.to_html(blocks))
    ids = [attrs["id"] for _, attrs in page.tags if attrs.get("id")]
    assert ids and len(ids) == len(set(ids))


def test_validation_sections_are_rendered_markdown(blocks):
    page = Page(report.to_html(blocks))
    headings = [t for t, _ in page.tags if t in ("h1", "h2", "h3")]
    assert headings.count("h1") == 1 and headings.count("h2") >= 4
    assert "## " not in " ".join(page.text)


def test_stdout_markdown_keeps_terminal_plots(blocks):
    text = report.to_markdown(blocks)
    assert not re.search(r"!\[[^\]]*\]\(", text) and "<svg" not in text  # no image
    assert text.count("```text") == len(figure_blocks(blocks))
    assert "| --- |" in text


def test_markdown_with_figure_files(session, blocks, tmp_path):
    out = tmp_path / "review.md"
    written = report.write_report(blocks, out)
    folder = tmp_path / "review_figures"
    assert written[0] == out and all(p.parent == folder for p in written[1:])
    assert len(written) == 1 + len(figure_blocks(blocks))
    text = out.read_text(encoding="utf-8")
    links = re.findall(r"!\[([^\]]*)\]\(([^)]+)\)", text)
    assert [Path(link) for _, link in links] == [p.relative_to(tmp_path) for p in written[1:]]
    assert "Damping ratio against wind speed (unstable below zero)" in [a for a, _ in links]
    assert "```text" not in text  # the figures are images now
    for path in written[1:]:
        root = ET.parse(path).getroot()
        assert root.tag.endswith("svg")
    damping = next(p for p in written if p.name.endswith("damping_vs_speed.svg"))
    assert "flutter" in damping.read_text(encoding="utf-8")
    # written again: the same files, no temporary file left
    assert report.write_report(blocks, out) == written
    assert not list(tmp_path.rglob(".*.tmp"))


def test_html_file_is_one_file(blocks, tmp_path):
    out = tmp_path / "review.html"
    assert report.write_report(blocks, out) == [out]
    assert list(tmp_path.iterdir()) == [out]
    assert Page(out.read_text(encoding="utf-8")).count("svg") == 3


def test_an_output_never_replaces_an_input(blocks, tmp_path):
    session_file = tmp_path / "gb.json"
    session_file.write_text("{}")
    with pytest.raises(InputError) as caught:
        report.write_report(blocks, session_file, inputs=[session_file], name="--out")
    assert caught.value.paths == ["--out"]
    assert session_file.read_text() == "{}"


def test_a_figure_that_cannot_be_drawn_is_said_so():
    def broken(plt, data):
        raise ValueError("a figure that fails")

    blocks = [report.Block("h1", "R"), report.Block("pre", "ascii plot", panel=(broken, ({},)))]
    page = report.to_html(blocks)
    assert "cannot be drawn as SVG: ValueError: a figure that fails" in page
    assert "<pre>ascii plot</pre>" in page


def test_a_stored_result_of_another_shape_still_reports(session):
    blocks = report.result_blocks("stability", {"critical": [{"kind": "flutter"}]})
    assert "cannot be shown" in report.to_html(blocks)
