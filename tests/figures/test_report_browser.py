"""report.html in a real browser: headless Chromium (Debian's `chromium`) driven by playwright.

The report is built from the small test warehouse (figures from `intervals_db`, the study
description table from `analysis.description`) and opened from disk with every network request
refused, as on a machine without a network. Checks: every chart was drawn by the inlined Vega bundle
(vega-embed replaced the static SVG) with as many data marks as the static SVG that vl-convert drew
of the same spec, the console shows no error, and the page asked for nothing but its own file.

No browser is downloaded: playwright drives the system Chromium (`executable_path`), which `.ci/run`
installs with apt when it is missing. Without Chromium or playwright the tests skip, saying which.
"""

from __future__ import annotations

import shutil
import xml.etree.ElementTree as ET
from pathlib import Path
from urllib.parse import urlparse

import pytest

from analysis.data import connect_read_only
from analysis.description import study_description_table
from figures.pipeline import SINGLE_FIGURES, VIEWER_PREFIX
from figures.report import build_report

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
if CHROMIUM is None:
    pytest.skip(
        "no Chromium on PATH: install Debian's chromium package (apt-get install chromium; .ci/run does)",
        allow_module_level=True,
    )
sync_api = pytest.importorskip(
    "playwright.sync_api", reason="playwright is not installed: pip install -c constraints.txt -e '.[test]'"
)

CHROMIUM_ARGS = (
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
    "--disable-component-update", "--disable-sync", "--no-first-run",
)  # fmt: skip
LOCAL_SCHEMES = ("file", "data", "blob", "about")
RENDER_TIMEOUT_MS = 60_000
# Vega draws every mark as a <g class="mark-... role-mark"> group of items; axes, legends and titles
# are drawn with marks too, inside their own role groups, and are not data marks.
GUIDES = (".role-axis", ".role-legend", ".role-title")
COUNT_DATA_MARKS = """() => Object.fromEntries([...document.querySelectorAll('div.figure')].map(d => {
  const svg = d.querySelector(':scope > .chart-wrapper > svg.marks');
  if (!svg) return [d.id, null];
  const groups = [...svg.querySelectorAll('g.role-mark')].filter(g => !g.closest('GUIDES'));
  return [d.id, groups.reduce((n, g) => n + g.children.length, 0)];
}))""".replace("GUIDES", ", ".join(GUIDES))
ALL_DRAWN = (
    "() => [...document.querySelectorAll('div.figure')]"
    ".every(d => d.querySelector('.chart-wrapper svg.marks'))"
)


def _figure_names() -> list[str]:
    return [*SINGLE_FIGURES, f"{VIEWER_PREFIX}_1"]


def static_data_marks(svg_text: str) -> int:
    """Data mark items of a static Vega SVG (vl-convert's), counted with the page's rule."""
    root = ET.fromstring(svg_text)
    parents = {child: parent for parent in root.iter() for child in parent}

    def classes(element: ET.Element) -> set[str]:
        return set(element.get("class", "").split())

    def in_guide(element: ET.Element) -> bool:
        guide = {g.removeprefix(".") for g in GUIDES}
        while element in parents:
            element = parents[element]
            if classes(element) & guide:
                return True
        return False

    return sum(len(list(g)) for g in root.iter() if "role-mark" in classes(g) and not in_guide(g))


@pytest.fixture(scope="module")
def report(intervals_db: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The report of the test warehouse with its intervals, so every figure (known truth too) is drawn.

    Its one table is the study description.
    """
    tables = tmp_path_factory.mktemp("browser_tables")
    con = connect_read_only(intervals_db)
    try:
        study_description_table(con).write_csv(tables / "study_description.csv")
    finally:
        con.close()
    return build_report(intervals_db, tmp_path_factory.mktemp("browser_report"), tables_dir=tables, n_views=1)


@pytest.fixture(scope="module")
def opened(report: Path) -> dict:
    """Open the report offline in headless Chromium; what it drew, logged and requested."""
    requests: list[str] = []
    refused: list[str] = []
    errors: list[str] = []
    with sync_api.sync_playwright() as playwright:
        try:
            browser = playwright.chromium.launch(executable_path=CHROMIUM, args=list(CHROMIUM_ARGS))
        except sync_api.Error as exc:
            pytest.skip(f"Chromium at {CHROMIUM} does not start headless: {exc}")
        try:
            context = browser.new_context(offline=True)

            def route(r) -> None:
                if urlparse(r.request.url).scheme in LOCAL_SCHEMES:
                    r.continue_()
                else:
                    refused.append(r.request.url)
                    r.abort()

            context.route("**/*", route)
            page = context.new_page()
            page.on("request", lambda request: requests.append(request.url))
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda exc: errors.append(f"uncaught: {exc}"))
            page.goto(report.as_uri(), wait_until="load")
            page.wait_for_function(ALL_DRAWN, timeout=RENDER_TIMEOUT_MS)
            marks = page.evaluate(COUNT_DATA_MARKS)
            table = page.inner_text("#table-study_description + table")
        finally:
            browser.close()
    return {"requests": requests, "refused": refused, "errors": errors, "marks": marks, "table": table}


def test_every_chart_is_drawn_with_the_marks_of_its_static_svg(report: Path, opened: dict) -> None:
    marks = opened["marks"]
    assert set(marks) == {f"fig-{name}" for name in _figure_names()}
    for name in _figure_names():
        expected = static_data_marks((report.parent / f"{name}.svg").read_text(encoding="utf-8"))
        assert expected > 0, f"{name}: the static SVG has no data marks"
        assert marks[f"fig-{name}"] == expected, (
            f"{name}: browser drew {marks[f'fig-{name}']}, static {expected}"
        )


def test_the_console_shows_no_error(opened: dict) -> None:
    assert opened["errors"] == []


def test_the_page_requests_nothing_but_its_own_file(report: Path, opened: dict) -> None:
    assert opened["refused"] == []
    schemes = {urlparse(u).scheme for u in opened["requests"]}
    assert schemes <= set(LOCAL_SCHEMES), opened["requests"]
    assert report.as_uri() in opened["requests"]


def test_the_study_description_table_is_on_the_page(opened: dict) -> None:
    assert "1,292 of 1,400" in opened["table"] and "candidates_per_scene" in opened["table"]


def test_the_mark_count_ignores_guides() -> None:
    svg = (
        '<svg xmlns="http://www.w3.org/2000/svg"><g class="mark-group role-axis">'
        '<g class="mark-rule role-mark"><line/><line/></g></g>'
        '<g class="mark-rect role-mark"><path d="M0,0h1"/><path d="M1,0h1"/>'
        '<path d="M2,0h1"/></g></svg>'
    )
    assert static_data_marks(svg) == 3
