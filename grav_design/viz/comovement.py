"""Co-moved fingertips of a layout (``co_moved`` in the layout JSON) as report traces.

Self-contained so that the report keeps a one-line hook: each co-moved fingertip is a cross
in its finger's colour, joined by a dashed line to the widget whose press moves it; the hover
text gives the widget, the finger and the distance to the nearest other widget.
"""

from __future__ import annotations

import html
from typing import Any

from grav_design.viz import colors as C


def co_moved_traces(layout: dict[str, Any] | None) -> list:
    """Plotly traces (markers + lines, mm) of every widget's co-moved fingertips; [] when none."""
    import plotly.graph_objects as go

    xs, ys, zs, cols, hover = [], [], [], [], []
    lx, ly, lz = [], [], []
    for w in (layout or {}).get("widgets", []) or []:
        entries = w.get("co_moved") if isinstance(w, dict) else None
        if not entries:
            continue
        p = w.get("position_mm") or [0.0, 0.0, 0.0]
        for e in entries:
            t = e.get("tip_mm")
            if not t or len(t) != 3:
                continue
            xs.append(t[0])
            ys.append(t[1])
            zs.append(t[2])  # noqa: E702
            cols.append(C.hex_color(C.FINGER_COLORS.get(e.get("finger"), C.WIDGET_COLOR)))
            d = e.get("to_nearest_other_widget_mm")
            hover.append(
                f"<b>{html.escape(str(e.get('finger')))}</b> moves along when "
                f"<b>{html.escape(str(w.get('name')))}</b> is pressed<br>"
                f"to the nearest other widget: {'-' if d is None else f'{d:.1f} mm'}"
            )
            lx += [p[0], t[0], None]
            ly += [p[1], t[1], None]
            lz += [p[2], t[2], None]  # noqa: E702
    if not xs:
        return []
    return [
        go.Scatter3d(
            x=xs,
            y=ys,
            z=zs,
            mode="markers",
            name="co-moved fingertips",
            legendgroup="co-moved",
            marker={"size": 5, "symbol": "x", "color": cols},
            hovertext=hover,
            hoverinfo="text",
            meta={"role": "co-moved"},
        ),
        go.Scatter3d(
            x=lx,
            y=ly,
            z=lz,
            mode="lines",
            name="co-moved (press -> tip)",
            legendgroup="co-moved",
            showlegend=False,
            line={"color": "#666", "width": 2, "dash": "dash"},
            hoverinfo="skip",
            meta={"role": "co-moved-lines"},
        ),
    ]
