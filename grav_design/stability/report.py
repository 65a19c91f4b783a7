"""The stability table of a GraV: for ``analyze`` (analysis.json key ``stability``) and the HTML
report (one self-contained section)."""

from __future__ import annotations

import html
from typing import Any

from grav_design.errors import GravError
from grav_design.grasp.core import Grasp
from grav_design.stability.core import stability

#: Parameters recorded by ``simulate --fingers releasable`` that a later analysis reuses.
_REUSED = ("friction", "max_force_n", "gravity", "tilt_deg", "contact_model")


def grav_stability(grav, obj) -> tuple[dict[str, Any] | None, str | None]:
    """The stability document of the grasp a GraV was simulated from, or (None, reason).

    The grasp is rebuilt from ``metadata["grasp"]`` on ``obj``; the parameters of a
    ``--fingers releasable`` run (``metadata["stability"]``) are reused, else the defaults.
    Returns :meth:`StabilityResult.to_dict` plus ``holds``, ``load_factor``, ``spare``,
    ``load_factor_without`` per finger, and the parameters.
    """
    if obj is None:
        return None, "the GraV has no object."
    gd = grav.metadata.get("grasp")
    if not isinstance(gd, dict) or "wrist_pose" not in gd:
        return None, "the GraV's metadata holds no grasp to check."
    rec = grav.metadata.get("stability") or {}
    kwargs = {k: rec[k] for k in _REUSED if k in rec}
    try:
        g = Grasp.from_dict(gd, obj=obj, source="grasp in the GraV's metadata")
        res = stability(g, **kwargs)
    except GravError as exc:
        return None, str(exc)
    doc = res.to_dict()
    for row, f in zip(doc["fingers"], res.fingers):
        row["load_factor_without"] = round(float(f["load_factor_without"]), 4)
    doc.update(
        holds=bool(res.holds),
        load_factor=round(float(res.load_factor), 4),
        spare=list(res.spare),
        gravity=[round(float(v), 6) for v in res.gravity],
        tilt_deg=res.tilt_deg,
        contact_model=res.contact_model,
        notes=list(res.notes),
    )
    return doc, None


def stability_section(doc: dict[str, Any] | None, simulated: dict[str, Any] | None = None) -> str:
    """A self-contained HTML ``<section id="stability">``: the per-finger table and the
    releasable sets (from :func:`grav_stability` ``doc``), or the lists a ``--fingers
    releasable`` simulation recorded (``simulated`` = ``metadata["stability"]``); "" without
    either."""
    if not doc and not simulated:
        return ""
    e = html.escape
    css = (
        "#stability table{border-collapse:collapse;margin:.4em 0}#stability td,#stability th{border:1px solid #ccc;"
        "padding:.2em .6em;text-align:left}#stability .req{color:#a00;font-weight:600}#stability .ok{color:#070}"
    )
    out = [f'<section id="stability"><style>{css}</style><h2>Stability: which fingers can let go</h2>']
    if doc:
        verdict = (
            f"holds (worst-case load factor {doc['load_factor']:.2f} of its weight), quality {doc['quality']:.3f}"
            if doc["holds"]
            else f"does not hold (load factor {doc['load_factor']:.2f})"
        )
        out.append(
            f"<p>{len(doc['contacts'])} contacts; mass {doc['mass_g']:.1f} g; friction {doc['friction']:g}; at most "
            f"{doc['max_force_n']:g} N per contact; gravity tilted up to {doc['tilt_deg']:g}°: {e(verdict)}; "
            f"force closure: {'yes' if doc['force_closure'] else 'no'}.</p>"
        )
        rows = "".join(
            f'<tr><td>{e(f["finger"])}</td><td class="{"req" if f["required"] else "ok"}">'
            f"{'required' if f['required'] else 'may leave'}</td><td>{f['quality_without']:.3f}</td>"
            f"<td>{f.get('load_factor_without', float('nan')):.2f}</td></tr>"
            for f in doc["fingers"]
        )
        out.append(
            "<table><caption>per finger (without it)</caption><tr><th>finger</th><th>grip</th>"
            f"<th>quality without</th><th>load factor without</th></tr>{rows}</table>"
        )
        exact = ", ".join(doc["releasable"]["exact"]) or "none"
        greedy = ", ".join(doc["releasable"]["greedy"]) or "none"
        out.append(f"<p>May leave together: {e(exact)} (exact largest set); {e(greedy)} (greedy).</p>")
        out.extend(f'<p class="note">{e(n)}</p>' for n in doc.get("notes", []))
    if simulated:
        spare = ", ".join(simulated.get("spare", [])) or "none"
        req = ", ".join(simulated.get("required", [])) or "none"
        out.append(
            f"<p>Simulated with <code>--fingers releasable</code>: every finger the grip can spare "
            f"({e(spare)}); required: {e(req)}.</p>"
        )
    out.append("</section>")
    return "".join(out)
