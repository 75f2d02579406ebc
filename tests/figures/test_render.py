"""PNG/SVG/HTML output of one small chart: sizes agree, HTML needs no network."""

from __future__ import annotations

import io
import re

import altair as alt
import polars as pl
import pytest
from PIL import Image

from figures.render import render_html, render_png, render_svg, save_chart, script_safe_json, spec_vl_version


def _chart() -> alt.Chart:
    data = pl.DataFrame({"x": [1, 2, 3], "y": [3.0, 1.0, 2.0]})
    return alt.Chart(data).mark_line().encode(x="x:Q", y="y:Q").properties(width=200, height=100)


def svg_size(svg: str) -> tuple[float, float]:
    """Width and height attributes of an SVG root."""
    width = float(re.search(r'<svg[^>]*\swidth="([\d.]+)"', svg).group(1))
    height = float(re.search(r'<svg[^>]*\sheight="([\d.]+)"', svg).group(1))
    return width, height


@pytest.mark.parametrize("scale", [1.5], ids=["scale1.5"])
def test_png_size_is_svg_size_times_scale(scale: float) -> None:
    spec = _chart().to_dict()
    width, height = svg_size(render_svg(spec))
    image = Image.open(io.BytesIO(render_png(spec, scale)))
    assert width >= 200 and height >= 100
    assert image.size == (round(width * scale), round(height * scale))


def test_png_rejects_non_positive_scale() -> None:
    with pytest.raises(ValueError, match="scale"):
        render_png(_chart().to_dict(), 0.0)


def test_html_is_offline_and_embeds_the_spec() -> None:
    page = render_html(_chart().to_dict(), "t")
    assert "vegaEmbed(" in page
    assert "cdn.jsdelivr" not in page and "<script src=" not in page
    assert len(page) > 100_000  # the inlined Vega bundle


def test_script_safe_json_cannot_close_a_script() -> None:
    assert "</script>" not in script_safe_json({"title": "</script><b>"})


def test_spec_version_matches_altair_schema() -> None:
    assert spec_vl_version(_chart().to_dict()) == alt.SCHEMA_VERSION.lstrip("v").rsplit(".", 1)[0]


def test_save_chart_writes_every_format(tmp_path) -> None:
    paths = save_chart(_chart(), tmp_path, "line")
    assert set(paths) == {"html", "png", "svg", "json"}
    assert all(p.stat().st_size > 0 for p in paths.values())
