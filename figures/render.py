"""Write a chart as interactive offline HTML, PNG and SVG with vl-convert (no browser needed)."""

from __future__ import annotations

import html
import json
from functools import cache
from pathlib import Path
from typing import Any

import vl_convert as vlc

DEFAULT_PNG_SCALE = 2.0
FORMATS = ("html", "png", "svg")


def chart_spec(chart: Any) -> dict[str, Any]:
    """The Vega-Lite spec of an Altair chart (or a spec dict passed through unchanged)."""
    return chart if isinstance(chart, dict) else chart.to_dict()


def spec_vl_version(spec: dict[str, Any]) -> str:
    """'6.4' from the spec's $schema URL, so vl-convert compiles with the version Altair wrote for."""
    schema = spec.get("$schema", "")
    version = schema.rsplit("/v", 1)[-1].removesuffix(".json") if "/v" in schema else ""
    major_minor = ".".join(version.split(".")[:2])
    return major_minor if major_minor in vlc.get_vegalite_versions() else vlc.get_vegalite_versions()[-1]


@cache
def javascript_bundle(vl_version: str) -> str:
    """Vega, Vega-Lite and vega-embed in one script (about 0.9 MB), for offline HTML."""
    # the stub makes `snippet` required; the function's signature is (snippet=None, vl_version=None),
    # and without a snippet the bundle puts vegaEmbed, vegaLite and vega on `window`
    return vlc.javascript_bundle(vl_version=vl_version)  # type: ignore[call-arg]


def render_svg(spec: dict[str, Any]) -> str:
    """SVG text of a spec."""
    return vlc.vegalite_to_svg(spec, vl_version=spec_vl_version(spec))


def render_png(spec: dict[str, Any], scale: float = DEFAULT_PNG_SCALE) -> bytes:
    """PNG bytes of a spec; its pixel size is the SVG's size times `scale`."""
    if not scale > 0:
        raise ValueError(f"png scale must be > 0, got {scale}")
    return vlc.vegalite_to_png(spec, vl_version=spec_vl_version(spec), scale=scale)


HTML_TEMPLATE = """<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>{title}</title>
<script>{bundle}</script></head>
<body><div id="vis"></div>
<script>vegaEmbed("#vis", {spec}, {{renderer: "svg", actions: true}});</script>
</body></html>
"""


def script_safe_json(spec: dict[str, Any]) -> str:
    """Spec as JSON that cannot close an inline <script> early."""
    return json.dumps(spec).replace("</", "<\\/")


def render_html(spec: dict[str, Any], title: str = "figure") -> str:
    """Self-contained interactive HTML: the JS libraries are inlined (cached bundle), so it opens offline."""
    bundle = javascript_bundle(spec_vl_version(spec))
    return HTML_TEMPLATE.format(title=html.escape(title), bundle=bundle, spec=script_safe_json(spec))


def save_chart(
    chart: Any, out_dir: str | Path, name: str, scale: float = DEFAULT_PNG_SCALE
) -> dict[str, Path]:
    """Write `<name>.html`, `<name>.png`, `<name>.svg` and the spec `<name>.vl.json` under `out_dir`.

    Returns format -> path ('html', 'png', 'svg', 'json').
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    spec = chart_spec(chart)
    paths = {fmt: out / f"{name}.{fmt}" for fmt in FORMATS}
    paths["html"].write_text(render_html(spec, name), encoding="utf-8")
    paths["png"].write_bytes(render_png(spec, scale))
    paths["svg"].write_text(render_svg(spec), encoding="utf-8")
    paths["json"] = out / f"{name}.vl.json"
    paths["json"].write_text(json.dumps(spec), encoding="utf-8")
    return paths
