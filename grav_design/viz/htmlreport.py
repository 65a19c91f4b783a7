"""The interactive HTML report: one self-contained file a designer opens next to Unity.

The page holds plotly.js inline (no network needed to open it), the 3-D scene (GraV points
per finger and cost band, object, hand, analysis layers, widgets with hover details), its own
small controls (cost bands, colouring) and the metrics tables. Coordinates shown are
millimetres in the object frame; costs are degrees of total joint rotation from the grasp.
"""

from __future__ import annotations

import copy
import html
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from grav_design.errors import GravError, printable
from grav_design.hand.names import FINGERS
from grav_design.io.atomic import atomic_path
from grav_design.jsonable import json_default_or_str
from grav_design.stability.report import stability_section
from grav_design.viz import colors as C
from grav_design.viz.comovement import co_moved_traces  # issue 17: co-moved fingertips
from grav_design.viz.embed import json_for_html
from grav_design.viz.geometry import cluster_simplify
from grav_design.viz.handmesh import REPORT_VOXEL_MM
from grav_design.viz.scene import Scene, build_scene, layer_label, public_mode

#: Largest number of GraV points written into a report (more are down-sampled).
MAX_POINTS = 60_000
#: Largest number of object-mesh triangles written into a report (more are simplified).
MAX_OBJECT_FACES = 40_000
#: Largest number of triangles per motion-boundary mesh in a report (more are simplified).
MAX_BOUNDARY_FACES = 12_000
BANDS = ("low", "medium", "high")


def sample_indices(n: int, max_points: int, seed: int = 0) -> np.ndarray:
    """Deterministic uniform sample of ``min(n, max_points)`` indices out of ``n``, sorted.

    Parameters
    ----------
    n, max_points : int
    seed : int
        Seed of the random generator (the same seed gives the same sample).

    Returns
    -------
    (k,) int64
    """
    if n <= max_points:
        return np.arange(n, dtype=np.int64)
    rng = np.random.default_rng(seed)
    return np.sort(rng.choice(n, size=max_points, replace=False)).astype(np.int64)


def band_edges(vmax: float) -> np.ndarray:
    """Edges (degrees) of the low / medium / high cost bands: thirds of ``[0, vmax]``."""
    vmax = float(vmax) if vmax > 0 else 1.0
    return np.array([0.0, vmax / 3.0, 2.0 * vmax / 3.0, vmax])


def _mesh_trace(
    go,
    layer,
    name: str,
    color,
    opacity: float = 1.0,
    legendgroup: str | None = None,
    max_faces: int | None = None,
    hover: str | None = None,
):
    v, f = layer.vertices, layer.faces
    if max_faces is not None and len(f) > max_faces:
        v, f = cluster_simplify(v, f, max_faces)
    vm = (np.asarray(v) * 1000.0).astype(np.float32)
    f = np.asarray(f, dtype=np.int32)
    return go.Mesh3d(
        x=vm[:, 0],
        y=vm[:, 1],
        z=vm[:, 2],
        i=f[:, 0],
        j=f[:, 1],
        k=f[:, 2],
        color=C.hex_color(color),
        opacity=opacity,
        name=name,
        legendgroup=legendgroup or name,
        flatshading=getattr(layer, "normals", None) is None,  # the hand's skin: smooth
        showlegend=True,
        hoverinfo="name" if hover is None else "text",
        hovertext=hover,
        lighting={"ambient": 0.45, "diffuse": 0.7, "specular": 0.1, "roughness": 0.8},
        meta={"role": "mesh", "kind": layer.kind},
    )


def _finger_table(grav, scene: Scene) -> list[dict[str, Any]]:
    rows = []
    for fi, name in enumerate(FINGERS):
        m = scene.finger == fi
        if not m.any():
            continue
        if hasattr(grav, "finger_summary"):
            s = dict(grav.finger_summary(name))
        else:
            c = scene.cost[m]
            s = {"finger": name, "points": int(m.sum()), "cost_min_deg": float(c.min()), "cost_max_deg": float(c.max())}
        rows.append(
            {
                "finger": name,
                "points": s.get("points"),
                "configurations evaluated": s.get("configurations_evaluated"),
                "configurations reachable": s.get("configurations_reachable"),
                "volume (cm³)": s.get("volume_cm3"),
                "cost min (deg)": s.get("cost_min_deg"),
                "cost max (deg)": s.get("cost_max_deg"),
                "bbox (mm)": _fmt_bbox(s.get("bbox_mm")),
            }
        )
    return rows


def _fmt_bbox(b) -> str:
    if not b:
        return ""
    lo, hi = b
    return " × ".join(f"{top - bottom:.0f}" for bottom, top in zip(lo, hi))


def _fmt(v) -> str:
    """A table cell or hover value as text a person reads (HTML-escaped): numbers rounded,
    a range ``lo – hi``, a vector ``x, y, z``, a list of names ``a, b``, nothing ``–``; never
    Python or JSON syntax."""
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (np.generic,)):
        v = v.item()
    if isinstance(v, float):
        if not np.isfinite(v):
            return "–"
        return f"{v:,.3f}".rstrip("0").rstrip(".") if abs(v) < 1e6 else f"{v:.4g}"
    if isinstance(v, int):
        return f"{v:,}" if abs(v) >= 10_000 else str(v)
    if isinstance(v, np.ndarray):
        v = v.tolist()
    if isinstance(v, (list, tuple)):
        if not v:
            return "–"
        if all(isinstance(x, (int, float, np.generic)) and not isinstance(x, bool) for x in v):
            return ", ".join(_fmt(float(x)) for x in v)
        if all(isinstance(x, str) for x in v):
            return ", ".join(html.escape(printable(x)) for x in v)
        return "; ".join(_fmt(x) for x in v[:20]) + (" …" if len(v) > 20 else "")
    if isinstance(v, dict):
        if not v:
            return "–"
        return "; ".join(f"{html.escape(printable(str(k)))}: {_fmt(x)}" for k, x in list(v.items())[:20])
    return html.escape(printable(str(v)))


def _fmt_range(lo: float, hi: float) -> str:
    return f"{_fmt(float(lo))} – {_fmt(float(hi))}"


def _table(rows: list[dict[str, Any]], caption: str) -> str:
    if not rows:
        return ""
    cols: list[str] = []
    for r in rows:
        for k in r:
            if k not in cols:
                cols.append(k)
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in cols)
    body = "".join("<tr>" + "".join(f"<td>{_fmt(r.get(c))}</td>" for c in cols) + "</tr>" for r in rows)
    return (
        f'<div class="scroll"><table><caption>{html.escape(caption)}</caption><thead><tr>{head}</tr></thead>'
        f"<tbody>{body}</tbody></table></div>"
    )


def _kv_table(d: dict[str, Any], caption: str) -> str:
    rows = [{"quantity": k, "value": v} for k, v in d.items()]
    return _table(rows, caption)


def _flat_row(d: dict) -> dict[str, Any]:
    """A table row from a dict: nested dicts of scalars become ``key.sub`` columns, a bbox
    ``{min, max, extent}`` becomes one ``extent`` cell, file lists are left out."""
    row: dict[str, Any] = {}
    for k, v in d.items():
        if k == "files":
            continue
        if isinstance(v, dict):
            if isinstance(v.get("extent"), (list, tuple)):
                row[f"{k} extent"] = " × ".join(f"{float(x):.0f}" for x in v["extent"])
                continue
            for kk, vv in v.items():
                if not isinstance(vv, (dict, list, tuple)):
                    row[f"{k}.{kk}"] = vv
        elif isinstance(v, (list, tuple)) and not all(isinstance(x, (int, float)) for x in v):
            continue
        else:
            row[k] = v
    return row


def _caption(key: str) -> str:
    return key.replace("_", " ").replace(".", " · ")


def _analysis_tables(summary: dict) -> str:
    """The analysis summary as tables: scalars in one key/value table; lists of records (per
    finger, per patch, per boundary) each as a table, with a sibling record that names a
    finger (e.g. the whole-hand row) appended to them."""
    if not summary:
        return ""
    tables: list[str] = []
    scalars: dict[str, Any] = {}

    def is_records(v) -> bool:
        return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)

    def walk(node: dict, prefix: str) -> None:
        lists = [k for k, v in node.items() if is_records(v)]
        for k, v in node.items():
            key = f"{prefix}{k}"
            if k in ("files", "format", "stability", "stability_reason"):  # stability: its own section
                continue
            if k in lists:
                rows = [_flat_row(x) for x in v]
                rows += [_flat_row(v2) for k2, v2 in node.items() if isinstance(v2, dict) and "finger" in v2]
                tables.append(_table(rows, _caption(key)))
            elif isinstance(v, dict) and "finger" in v and lists:
                continue  # appended to the sibling table
            elif (
                isinstance(v, dict)
                and v
                and all(isinstance(x, dict) for x in v.values())
                and all(not any(isinstance(y, dict) for y in x.values()) for x in v.values())
            ):
                tables.append(_table([{"name": kk, **_flat_row(vv)} for kk, vv in v.items()], _caption(key)))
            elif isinstance(v, dict):
                walk(v, f"{key}.")
            elif isinstance(v, (list, tuple)) and any(isinstance(x, str) for x in v):
                continue
            else:
                scalars[key] = v

    walk(summary, "")
    head = _kv_table(scalars, "analysis settings") if scalars else ""
    metrics = summary.get("metrics")
    if isinstance(metrics, dict) and "fingers" in metrics:
        vox = metrics.get("voxel_mm")
        vox = float(vox) if isinstance(vox, (int, float)) else 2.0
        # two different volumes sit side by side in these tables: say which is which
        head += (
            '<p class="note">volume_cm3 = the GraV volume: the image of the reachable joint region in '
            f"{html.escape(f'{vox:g}')} mm voxels (what the motion boundary encloses; the same number as "
            "the GraV table above and grav-design info); occupied_volume_cm3 = the voxels holding a raw "
            "point (it grows as the step shrinks).</p>"
        )
    return head + "".join(tables)


def analysis_html(summary: dict) -> str:
    """An analysis summary (``analysis.json``) as the report's tables (HTML)."""
    return _analysis_tables(summary)


_JS = r"""
(function () {
  var SIZES = {f4: Float32Array, f8: Float64Array, i1: Int8Array, u1: Uint8Array, i2: Int16Array,
               u2: Uint16Array, i4: Int32Array, u4: Uint32Array};
  function decode(v) {
    if (v && typeof v === 'object' && v.bdata !== undefined && SIZES[v.dtype]) {
      var bin = atob(v.bdata), buf = new ArrayBuffer(bin.length), u8 = new Uint8Array(buf);
      for (var i = 0; i < bin.length; i++) { u8[i] = bin.charCodeAt(i); }
      return Array.from(new SIZES[v.dtype](buf));
    }
    return v;
  }
  function setup(root) {
    var sid = root.dataset.scene;
    var gd = document.getElementById(sid + '-scene');
    var fig = JSON.parse(document.getElementById(sid + '-figure').textContent);
    var state = {fingers: {}, bands: {low: true, medium: true, high: true}, colour: 'cost'};
    var costs = fig.data.map(function (t) { return (t.meta && t.meta.role === 'points') ? decode(t.customdata) : null; });
    Plotly.newPlot(gd, fig.data, fig.layout, {responsive: true, displaylogo: false,
      toImageButtonOptions: {format: 'png', filename: sid, scale: 2}});
    function apply() {
      var vis = gd.data.map(function (t) {
        var m = t.meta || {};
        if (m.role === 'points') { return (state.fingers[m.finger] !== false && state.bands[m.band]) ? true : false; }
        if (m.role === 'finger-legend') { return state.fingers[m.finger] !== false ? true : 'legendonly'; }
        return t.visible === undefined ? true : t.visible;
      });
      Plotly.restyle(gd, {visible: vis});
    }
    function colour(mode) {
      state.colour = mode;
      var idx = [], col = [], scale = [];
      gd.data.forEach(function (t, i) {
        var m = t.meta || {};
        if (m.role !== 'points') { return; }
        idx.push(i);
        col.push(mode === 'finger' ? m.color : costs[i]);
        scale.push(mode === 'cost' && m.colorbar === true);
      });
      if (idx.length) { Plotly.restyle(gd, {'marker.color': col, 'marker.showscale': scale}, idx); }
    }
    gd.on('plotly_legendclick', function (ev) {
      var m = ev.data[ev.curveNumber].meta || {};
      if (m.role === 'finger-legend') { state.fingers[m.finger] = (state.fingers[m.finger] === false); apply(); return false; }
      return true;
    });
    gd.on('plotly_legenddoubleclick', function (ev) {
      var m = ev.data[ev.curveNumber].meta || {};
      if (m.role === 'finger-legend') {
        var only = Object.keys(state.fingers).every(function (f) { return (f === m.finger) === (state.fingers[f] !== false); });
        Object.keys(state.fingers).forEach(function (f) { state.fingers[f] = only ? true : (f === m.finger); });
        apply(); return false;
      }
      return true;
    });
    fig.data.forEach(function (t) { if (t.meta && t.meta.role === 'finger-legend') { state.fingers[t.meta.finger] = true; } });
    root.querySelectorAll('input[data-band]').forEach(function (box) {
      box.addEventListener('change', function () { state.bands[box.dataset.band] = box.checked; apply(); });
    });
    root.querySelectorAll('input[data-colour]').forEach(function (r) {
      r.addEventListener('change', function () { if (r.checked) { colour(r.value); } });
    });
    root.querySelectorAll('button[data-view]').forEach(function (b) {
      b.addEventListener('click', function () {
        var eye = JSON.parse(b.dataset.eye), up = JSON.parse(b.dataset.up);
        Plotly.relayout(gd, {'scene.camera.eye': eye, 'scene.camera.up': up, 'scene.camera.center': {x: 0, y: 0, z: 0}});
      });
    });
  }
  document.querySelectorAll('section[data-scene]').forEach(setup);
})();
"""

_CSS = """
body { font-family: system-ui, -apple-system, 'Segoe UI', Roboto, sans-serif; margin: 0 1.5rem 2rem; color: #222; }
h1 { font-size: 1.35rem; margin: 1rem 0 0.2rem; } h2 { font-size: 1.15rem; margin-top: 1.8rem; }
h3 { font-size: 1rem; margin-top: 1.2rem; }
.sub { color: #555; margin: 0 0 0.6rem; } .note { color: #7a4a00; }
#grav-nav { position: sticky; top: 0; z-index: 10; background: #fff; border-bottom: 1px solid #ddd;
            padding: 0.45rem 0; display: flex; flex-wrap: wrap; gap: 0.3rem 1rem; }
#grav-nav a { color: #1f5fa8; text-decoration: none; } #grav-nav a:hover { text-decoration: underline; }
section.grav-section { scroll-margin-top: 3rem; border-top: 1px solid #eee; margin-top: 1.2rem; }
.controls { display: flex; flex-wrap: wrap; gap: 1.4rem; align-items: center; padding: 0.4rem 0; }
.controls fieldset { border: 1px solid #ddd; border-radius: 6px; padding: 0.2rem 0.7rem; }
.grav-scene { width: 100%; height: 640px; border: 1px solid #eee; }
.scroll { overflow-x: auto; }
table { border-collapse: collapse; margin: 0.8rem 0; font-size: 0.9rem; }
caption { text-align: left; font-weight: 600; padding: 0.3rem 0; }
th, td { border: 1px solid #ddd; padding: 0.25rem 0.6rem; text-align: right; }
th:first-child, td:first-child { text-align: left; }
th { background: #f4f4f6; }
img.figure { max-width: 100%; height: auto; border: 1px solid #eee; }
.swatch { display: inline-block; width: 0.8em; height: 0.8em; border-radius: 2px; margin-right: 0.3em; }
"""


@dataclass
class Section:
    """One part of a report page: an anchor, a title for the navigation, and its HTML.

    A page is a list of sections (:func:`build_page`); anything can add one. ``html`` is
    trusted markup: build it with :func:`table_html`, :func:`image_html`, ``html.escape``
    for text, or :func:`scene_section` for a 3-D scene.
    """

    id: str
    title: str
    html: str
    info: dict = field(default_factory=dict)
    scene: bool = False


def section_id(text: str, taken: set[str] | None = None) -> str:
    """An HTML id from any text: lower-case ``[a-z0-9-]``, unique within ``taken`` (updated)."""
    import re

    base = re.sub(r"[^a-z0-9]+", "-", str(text).lower()).strip("-") or "section"
    if base[0].isdigit():
        base = "s-" + base
    sid, k = base, 2
    while taken is not None and sid in taken:
        sid, k = f"{base}-{k}", k + 1
    if taken is not None:
        taken.add(sid)
    return sid


def table_html(rows: list[dict[str, Any]], caption: str) -> str:
    """A table (HTML) from records; cells are formatted for reading (see :func:`_fmt`)."""
    return _table(rows, caption)


def image_html(path: str | os.PathLike, alt: str, caption: str | None = None) -> str:
    """A PNG embedded in the page (a data URI: the page stays one file)."""
    import base64

    data = base64.b64encode(Path(path).read_bytes()).decode("ascii")
    cap = f'<figcaption class="sub">{html.escape(caption)}</figcaption>' if caption else ""
    return (
        f'<figure><img class="figure" alt="{html.escape(alt, quote=True)}" '
        f'src="data:image/png;base64,{data}">{cap}</figure>'
    )


def _scene_annotations(scene: Scene) -> list[dict[str, Any]]:
    """Widget labels in 3-D: boxed text with an arrow to the widget, readable at any zoom."""
    out = []
    for k, w in enumerate(scene.widgets):
        p = w.position * 1000.0
        text = html.escape(printable(w.name)) + ("" if w.cost_deg is None else f" ({w.cost_deg:.0f}°)")
        out.append(
            {
                "x": float(p[0]),
                "y": float(p[1]),
                "z": float(p[2]),
                "text": text,
                "showarrow": True,
                "arrowhead": 0,
                "arrowwidth": 1.2,
                "arrowcolor": "#333",
                # staggered so that labels of neighbouring widgets do not cover each other
                "ax": 45 if k % 2 == 0 else -45,
                "ay": -(28 + 26 * ((k // 2) % 4)),
                "font": {"size": 14, "color": "#111"},
                "bgcolor": "rgba(255,255,255,0.92)",
                "bordercolor": C.hex_color(C.FINGER_COLORS.get(w.finger, C.WIDGET_COLOR)),
                "borderwidth": 1.5,
                "borderpad": 3,
            }
        )
    return out


def scene_section(
    scene: Scene,
    sid: str = "grav",
    title: str | None = None,
    max_points: int = MAX_POINTS,
    cost_range_deg=None,
    scale_note: str | None = None,
    intro: str | None = None,
    analysis_tables: bool = True,
    eye_direction=None,
) -> Section:
    """A report section with one interactive 3-D scene, its controls and its metrics tables.

    Parameters
    ----------
    scene : Scene (:func:`grav_design.viz.scene.build_scene`)
    sid : str
        The section's id (the page's elements are ``{sid}-scene``, ``{sid}-figure``,
        ``{sid}-data``); make it with :func:`section_id`.
    title : str, optional
    max_points : int
        GraVs with more points are shown as a deterministic uniform sample of this many.
    cost_range_deg : (lo, hi), optional
        Colour range; pictures of one comparison share one (default 0 .. max cost).
    scale_note : str, optional
        Where the colour range comes from (shown with the colour bar).
    intro : str, optional
        A sentence under the heading (plain text).
    analysis_tables : bool
        Add the analysis summary's tables (leave out when another section shows them).
    eye_direction : (3,) float, optional
        Direction from the scene towards the eye of the first view (e.g. the camera of a PNG
        rendered with ``view="auto"``: ``eye - target``); default an iso view. A "picture"
        view button returns to it.

    Returns
    -------
    Section, whose ``info`` holds ``points_total``, ``points_shown``, ``downsampled``,
    ``bands_deg``, ``traces``, ``widgets`` and ``cost_range_deg``.
    """
    import plotly.graph_objects as go  # lazy: plotly is heavy (the package import stays light)

    n = len(scene.points)
    idx = sample_indices(n, max_points)
    lo, hi = C.cost_range(scene.cost, *(cost_range_deg or (None, None)))
    edges = _band_edges_of(scene, hi)
    note = scale_note or (
        f"scale set to {lo:g}–{hi:g}°" if cost_range_deg else f"0 to this GraV's highest cost, {hi:.0f}°"
    )
    traces = _point_traces(go, scene, idx, edges, lo, hi)
    traces += _mesh_traces(go, scene)
    widget_traces, widget_rows = _widget_traces(go, scene)
    traces += widget_traces
    traces.extend(co_moved_traces(scene.layout))
    eye = _first_eye(eye_direction)
    fig_json = _figure_json(go, traces, scene, eye, sid)
    meta = scene.metadata
    shown = len(idx)
    down = shown < n
    summary_rows = _summary_rows(scene, n, shown, lo, hi, note)
    info = {
        "points_total": n,
        "points_shown": shown,
        "downsampled": down,
        "bands_deg": edges.tolist(),
        "traces": len(traces),
        "widgets": [w.name for w in scene.widgets],
        "cost_range_deg": [float(lo), float(hi)],
    }
    finger_rows = _finger_table(scene.grav, scene)
    data_block = json_for_html(
        {
            "summary": summary_rows,
            "fingers": finger_rows,
            "widgets": widget_rows,
            "analysis": scene.analysis.get("summary", {}),
            "report": info,
        },
        default=json_default_or_str,
    )
    sub = [
        f"{n:,} points",
        f"step {meta.get('step_deg')}°" if meta.get("step_deg") is not None else None,
        f"created {meta.get('created_utc')}" if meta.get("created_utc") else None,
        "coordinates: object frame, mm; cost: total joint rotation from the grasp pose, degrees",
        f"colour scale {lo:g}–{hi:.0f}° ({note})",
    ]
    notes = list(scene.notes)
    if down:
        notes.insert(
            0,
            f"showing {shown:,} of {n:,} points (uniform random sample, seed 0) to keep the file small; "
            "the tables use all points",
        )
    heading = title or f"{scene.object_name} · {scene.hand_name}"
    parts = [
        f"<h2>{html.escape(heading)}</h2>",
        f'<p class="sub">{html.escape(intro)}</p>' if intro else "",
        f'<p class="sub">{html.escape(" · ".join(s for s in sub if s))}</p>',
        "".join(f'<p class="note">{html.escape(t)}.</p>' for t in notes),
        _controls_html(sid, edges, eye if eye_direction is not None else None),
        f'<div id="{sid}-scene" class="grav-scene"></div>',
        '<p class="sub">Drag to rotate, scroll to zoom, right-drag to pan. Click a finger in the legend to hide or show it '
        "(double-click: only that finger). Hover a point or widget for its numbers.</p>",
        "<h3>Metrics</h3>",
        _kv_table(summary_rows, "GraV"),
        _table(finger_rows, "per finger (volume: the GraV volume, 2 mm voxels, as grav-design info)"),
        _table(widget_rows, "widgets (mm, degrees)") if widget_rows else "",
        _kv_table(
            {k: v for k, v in scene.layout.items() if k != "widgets" and not isinstance(v, (dict, list))}, "layout"
        )
        if scene.layout
        else "",
        _analysis_tables(scene.analysis.get("summary", {})) if analysis_tables else "",
        _stability_section(scene.analysis.get("summary", {}), meta),
        f'<script type="application/json" id="{sid}-figure">{fig_json}</script>',
        f'<script type="application/json" id="{sid}-data">{data_block}</script>',
    ]
    return Section(sid, heading, "\n".join(p for p in parts if p), info, scene=True)


def _band_edges_of(scene: Scene, hi: float) -> np.ndarray:
    """The cost-band edges, degrees: the analysis' own when it gives two, else :func:`band_edges`."""
    edges = band_edges(hi)
    given = (scene.analysis.get("summary", {}).get("settings") or {}).get("band_edges_deg")
    if isinstance(given, (list, tuple)) and len(given) == 2 and 0 < float(given[0]) < float(given[1]):
        edges = np.array([0.0, float(given[0]), float(given[1]), max(hi, float(given[1]))])
    return edges


_COLORBAR = {
    "title": {"text": "cost (deg)<br>joint rotation<br>from the grasp", "side": "top", "font": {"size": 12}},
    "len": 0.55,
    "thickness": 14,
    "x": 1.0,
    "xanchor": "right",
    "y": 0.5,
    "yanchor": "middle",
}


def _point_traces(go, scene: Scene, idx, edges, lo: float, hi: float) -> list:
    """The GraV's points (the sample ``idx``): per finger a legend entry and one trace per cost
    band, coloured by cost; the first carries the colour bar."""
    pts = (scene.points[idx] * 1000.0).astype(np.float32)
    cost = scene.cost[idx].astype(np.float32)
    fing = scene.finger[idx]
    band = np.clip(np.searchsorted(edges[1:-1], cost, side="right"), 0, 2)
    traces = []
    scale = C.plotly_colorscale()
    first_points = True
    for fi, name in enumerate(FINGERS):
        fm = fing == fi
        if not fm.any():
            continue
        fcol = C.hex_color(C.FINGER_COLORS[name])
        traces.append(
            go.Scatter3d(
                x=[None],
                y=[None],
                z=[None],
                mode="markers",
                name=f"{name} ({int(np.sum(scene.finger == fi)):,} points)",
                legendgroup=name,
                showlegend=True,
                marker={"size": 6, "color": fcol},
                hoverinfo="skip",
                meta={"role": "finger-legend", "finger": name},
            )
        )
        for b, bname in enumerate(BANDS):
            m = fm & (band == b)
            if not m.any():
                continue
            marker = {
                "size": 2,
                "color": cost[m],
                "colorscale": scale,
                "cmin": lo,
                "cmax": hi,
                "showscale": first_points,
                "opacity": 0.9,
            }
            if first_points:
                marker["colorbar"] = copy.deepcopy(_COLORBAR)
            traces.append(
                go.Scatter3d(
                    x=pts[m, 0],
                    y=pts[m, 1],
                    z=pts[m, 2],
                    mode="markers",
                    marker=marker,
                    customdata=cost[m],
                    name=f"{name} {bname}",
                    legendgroup=name,
                    showlegend=False,
                    hovertemplate=(
                        f"<b>{name}</b><br>cost %{{customdata:.1f}}°<br>"
                        "x %{x:.1f} mm<br>y %{y:.1f} mm<br>z %{z:.1f} mm<extra></extra>"
                    ),
                    meta={"role": "points", "finger": name, "band": bname, "color": fcol, "colorbar": first_points},
                )
            )
            first_points = False
    return traces


def _mesh_traces(go, scene: Scene) -> list:
    """Object, hand, blockers, haptic patches and boundaries as mesh traces (hand parts share one legend entry)."""
    traces = []
    shown_labels: set[str] = set()
    for layer in scene.meshes:
        label = layer_label(layer)
        if layer.kind == "object":
            traces.append(_mesh_trace(go, layer, label, layer.color, max_faces=MAX_OBJECT_FACES))
        elif layer.kind == "hand":
            tr = _mesh_trace(go, layer, label, layer.color, legendgroup="hand")
            tr.showlegend = label not in shown_labels
            traces.append(tr)
        elif layer.kind == "blocker":
            traces.append(
                _mesh_trace(
                    go,
                    layer,
                    label,
                    layer.color,
                    opacity=layer.alpha,
                    legendgroup="blockers",
                    max_faces=MAX_OBJECT_FACES,
                )
            )
        elif layer.kind == "patch":
            hover = "<br>".join(
                [html.escape(label)] + [f"{html.escape(str(k))}: {_fmt(v)}" for k, v in layer.info.items()]
            )
            traces.append(_mesh_trace(go, layer, label, layer.color, hover=hover, max_faces=MAX_OBJECT_FACES))
        elif layer.kind == "boundary":
            tr = _mesh_trace(go, layer, label, layer.color, opacity=0.22, max_faces=MAX_BOUNDARY_FACES)
            if layer.info.get("hidden"):
                tr.visible = "legendonly"
            traces.append(tr)
        shown_labels.add(label)
    return traces


def _widget_traces(go, scene: Scene) -> tuple[list, list[dict]]:
    """(the widgets as diamonds and their normals as lines, one table row per widget)."""
    if not scene.widgets:
        return [], []
    widget_rows = []
    wp = np.stack([w.position for w in scene.widgets]) * 1000.0
    tips = wp + np.stack([w.normal for w in scene.widgets]) * 12.0
    widget_hover: list[str] = []
    for w in scene.widgets:
        lines = [f"<b>{html.escape(w.name)}</b>", f"finger: {html.escape(w.finger)}"]
        for k, v in w.info.items():
            if k in ("name", "finger"):
                continue
            lines.append(f"{html.escape(str(k))}: {_fmt(v)}")
        widget_hover.append("<br>".join(lines))
        row = {"widget": w.name, "finger": w.finger}
        row.update({k: v for k, v in w.info.items() if k not in ("name", "finger")})
        widget_rows.append(row)
    markers = go.Scatter3d(
        x=wp[:, 0],
        y=wp[:, 1],
        z=wp[:, 2],
        mode="markers",
        name="widgets",
        legendgroup="widgets",
        text=[w.name for w in scene.widgets],
        marker={
            "size": 9,
            "symbol": "diamond",
            "color": [C.hex_color(C.FINGER_COLORS.get(w.finger, C.WIDGET_COLOR)) for w in scene.widgets],
            "line": {"width": 2, "color": "#111"},
        },
        hovertext=widget_hover,
        hoverinfo="text",
        meta={"role": "widgets"},
    )
    lx, ly, lz = [], [], []
    for a, b in zip(wp, tips):
        lx += [a[0], b[0], None]
        ly += [a[1], b[1], None]
        lz += [a[2], b[2], None]
    normals = go.Scatter3d(
        x=lx,
        y=ly,
        z=lz,
        mode="lines",
        name="widget normals",
        legendgroup="widgets",
        showlegend=False,
        line={"color": "#222", "width": 3},
        hoverinfo="skip",
        meta={"role": "widget-normals"},
    )
    return [markers, normals], widget_rows


def _first_eye(eye_direction) -> dict[str, float]:
    """The plotly camera eye of the first view: along ``eye_direction`` (2.1 from the centre), else iso."""
    eye = {"x": 1.2, "y": -1.6, "z": 0.9}
    if eye_direction is not None:
        d = np.asarray(eye_direction, float).reshape(3)
        if np.linalg.norm(d) > 1e-12:
            d = 2.1 * d / np.linalg.norm(d)
            eye = {"x": round(float(d[0]), 4), "y": round(float(d[1]), 4), "z": round(float(d[2]), 4)}
    return eye


def _figure_json(go, traces: list, scene: Scene, eye: dict[str, float], sid: str) -> str:
    """The plotly figure of the traces as JSON for a ``<script>`` element."""
    fig = go.Figure(traces)
    fig.update_layout(
        template="plotly_white",
        margin={"l": 0, "r": 0, "t": 10, "b": 0},
        height=640,
        # the legend sits top-left, the colour bar on the right: they never overlap
        legend={
            "itemsizing": "constant",
            "title": {"text": "click: show/hide"},
            "x": 0.0,
            "xanchor": "left",
            "y": 1.0,
            "yanchor": "top",
            "bgcolor": "rgba(255,255,255,0.8)",
        },
        scene={
            "aspectmode": "data",
            "xaxis": {"title": {"text": "x (mm)"}},
            "yaxis": {"title": {"text": "y (mm)"}},
            "zaxis": {"title": {"text": "z (mm)"}},
            "camera": {"eye": eye},
            "annotations": _scene_annotations(scene),
        },
        uirevision=sid,
    )
    return json_for_html(fig.to_json())


def _summary_rows(scene: Scene, n: int, shown: int, lo: float, hi: float, note: str) -> dict[str, Any]:
    """The GraV's key-value table (object, hand, points, settings, cost range, volumes)."""
    meta = scene.metadata
    grav = scene.grav
    rows = {
        "object": scene.object_name,
        "hand": scene.hand_name,
        "points": n,
        "points shown in 3-D": shown,
        "step (deg)": meta.get("step_deg"),
        "backend": meta.get("backend"),
        "simulation time (s)": meta.get("seconds"),
        "elements": meta.get("elements"),
        "blockers": meta.get("blockers"),
        "cost range (deg)": _fmt_range(scene.cost.min(), scene.cost.max()) if n else None,
        "colour scale (deg)": f"{_fmt_range(lo, hi)} ({note})",
    }
    if grav is not None and hasattr(grav, "volume_cm3") and n:
        try:
            vols = grav.volumes_cm3()
            rows["volume (cm³): per finger; all fingers"] = (
                ", ".join(f"{f} {v:.1f}" for f, v in vols.items() if f != "hand") + f"; {vols['hand']:.1f}"
            )
        except GravError:
            pass
    return rows


def _controls_html(sid: str, edges, picture_eye: dict[str, float] | None) -> str:
    """The scene's controls: cost-band checkboxes, cost/finger colouring, view buttons
    (``picture``: the first view's eye, when it came from a picture)."""
    band_boxes = "".join(
        f'<label><input type="checkbox" data-band="{b}" checked> {b} ({edges[i]:.0f}–{edges[i + 1]:.0f}°)</label> '
        for i, b in enumerate(BANDS)
    )
    views = {
        "front": ({"x": 0, "y": -2.2, "z": 0}, {"x": 0, "y": 0, "z": 1}),
        "side": ({"x": 2.2, "y": 0, "z": 0}, {"x": 0, "y": 0, "z": 1}),
        "top": ({"x": 0, "y": 0, "z": 2.2}, {"x": 0, "y": 1, "z": 0}),
        "iso": ({"x": 1.2, "y": -1.6, "z": 0.9}, {"x": 0, "y": 0, "z": 1}),
    }
    if picture_eye is not None:
        views["picture"] = (picture_eye, {"x": 0, "y": 0, "z": 1})
    view_buttons = "".join(
        f"<button type=\"button\" data-view=\"{k}\" data-eye='{html.escape(json_for_html(e))}' data-up='{html.escape(json_for_html(u))}'>{k}</button> "
        for k, (e, u) in views.items()
    )
    legend_swatches = " ".join(
        f'<span><span class="swatch" style="background:{C.hex_color(C.FINGER_COLORS[f])}"></span>{f}</span>'
        for f in FINGERS
    )
    return "\n".join(
        [
            '<div class="controls">',
            f"<fieldset><legend>cost band</legend>{band_boxes}</fieldset>",
            f'<fieldset><legend>colour</legend><label><input type="radio" name="{sid}-colour" data-colour value="cost" '
            f'checked> cost</label> <label><input type="radio" name="{sid}-colour" data-colour value="finger"> finger'
            f"</label> &nbsp;{legend_swatches}</fieldset>",
            f"<fieldset><legend>view</legend>{view_buttons}</fieldset>",
            "</div>",
        ]
    )


def build_page(title: str, sections: list[Section], subtitle: str | None = None) -> str:
    """A self-contained page (plotly inline, no network) of the sections, in order, with a
    navigation bar when there is more than one."""
    from plotly.offline import get_plotlyjs

    ids: set[str] = set()
    for sec in sections:
        if sec.id in ids:
            raise GravError(f"two report sections share the id '{sec.id}'.")
        ids.add(sec.id)
    nav = ""
    if len(sections) > 1:
        nav = (
            '<nav id="grav-nav">'
            + "".join(f'<a href="#{html.escape(s.id, quote=True)}">{html.escape(s.title)}</a>' for s in sections)
            + "</nav>"
        )
    body = "".join(
        f'<section id="{html.escape(s.id, quote=True)}" class="grav-section"'
        + (f' data-scene="{html.escape(s.id, quote=True)}"' if s.scene else "")
        + f">\n{s.html}\n</section>\n"
        for s in sections
    )
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{html.escape(title)}</title>",
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<style>{_CSS}</style>",
        f"<script>{get_plotlyjs()}</script>",
        "</head><body>",
        f"<h1>{html.escape(title)}</h1>",
        f'<p class="sub">{html.escape(subtitle)}</p>' if subtitle else "",
        nav,
        body,
        f"<script>{_JS}</script>",
        "</body></html>",
    ]
    return "\n".join(p for p in parts if p)


def build_report_html(
    scene: Scene,
    max_points: int = MAX_POINTS,
    title: str | None = None,
    cost_range_deg=None,
    sections: list[Section] | None = None,
    scale_note: str | None = None,
) -> tuple[str, dict[str, Any]]:
    """The report page of one scene as text, plus a summary of what it contains.

    ``sections`` are appended after the scene's own section (id ``grav``).

    Returns
    -------
    html : str
    info : dict with ``points_total``, ``points_shown``, ``downsampled`` (bool), ``bands_deg``
        (4 edges), ``traces`` (number), ``widgets`` (names), ``cost_range_deg``.
    """
    head_title = title or f"GraV report: {scene.object_name} · {scene.hand_name}"
    sec = scene_section(
        scene,
        "grav",
        title="3-D scene and metrics",
        max_points=max_points,
        cost_range_deg=cost_range_deg,
        scale_note=scale_note,
    )
    return build_page(head_title, [sec, *(sections or [])]), sec.info


def _stability_section(summary: dict, meta: dict) -> str:
    """The stability table (grav_design.stability.report), self-contained."""
    return stability_section((summary or {}).get("stability"), (meta or {}).get("stability"))


def report(
    grav,
    obj=None,
    hand=None,
    layout=None,
    analysis=None,
    out: str | os.PathLike = "report.html",
    max_points: int = MAX_POINTS,
    title: str | None = None,
    cost_range_deg=None,
    sections: list[Section] | None = None,
) -> Path:
    """Write the interactive HTML report: one self-contained file (no network needed).

    Parameters
    ----------
    grav : GraV or path to a ``.grav.npz``
    obj, hand, layout, analysis : see :func:`grav_design.viz.render`
    out : path of the ``.html`` file (written atomically)
    max_points : int
        GraVs with more points are shown as a deterministic uniform sample of this many (the
        page says so; the tables use every point).
    title : str, optional
    cost_range_deg : (lo, hi), optional; colour range, default 0 .. max cost
    sections : list of Section, optional
        More sections after the scene (see :func:`build_page`).

    Returns
    -------
    Path
    """
    out = Path(out)
    if out.suffix.lower() not in (".html", ".htm"):
        raise GravError(f"report writes an HTML file; give an output name ending in .html, not {out.name!r}.")
    if int(max_points) < 1:
        raise GravError(f"max_points must be at least 1, got {max_points}.")
    scene = build_scene(
        grav, obj=obj, hand=hand, layout=layout, analysis=analysis, hand_sectors=8, hand_voxel_mm=REPORT_VOXEL_MM
    )
    text, _ = build_report_html(
        scene, max_points=int(max_points), title=title, cost_range_deg=cost_range_deg, sections=sections
    )
    return write_page(out, text)


def write_page(out: str | os.PathLike, text: str) -> Path:
    """Write the page atomically with the usual file permissions; returns the path."""
    out = Path(out)
    with atomic_path(out, suffix=".html") as tmp:
        tmp.write_text(text, encoding="utf-8")
        public_mode(tmp)
    return out
