"""Make the pictures of docs/comovement.md from real tool output (rerunnable).

    python docs/make_comovement_figures.py [--out docs/images]

1. ``comovement-fork.png``: the workshop's four widgets on the fork's writing tripod (ring and
   little free, 5 degrees), laid out without and with co-movement; crosses are the fingertips
   that move along when a widget is pressed (``typical``), dashed lines join press and tip.
2. ``pinch-free-hand.png``: thumb:index pinch targets of the free (flat) hand at 5 degrees,
   coloured by their combined cost, over the two digits' pad clouds.
3. ``pinch-thumb-little.png``: thumb:little pinch targets of the free hand at 5 degrees over the
   two pad clouds; the cheapest target's pair of configurations drawn as capsules; and the
   section through both tip-sphere centres and the target (the two pads, the pressed pulps).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from types import SimpleNamespace

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402


def _axes_equal(ax, pts):
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    c, r = (lo + hi) / 2, (hi - lo).max() / 2
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(c[2] - r, c[2] + r)


def fork_figure(out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from grav_design.demo import DEMO_WIDGETS, LAYOUT_SETTINGS
    from grav_design.grasp import grasp_from_template
    from grav_design.hand import get_hand
    from grav_design.layout.optimize import midas_report, optimize_layout
    from grav_design.objects import get_object
    from grav_design.simulate import simulate

    obj = get_object("fork")
    grasp = grasp_from_template(get_hand("adult-male-50"), obj, "writing_tripod", frame="handle")
    grav = simulate(grasp, step_deg=5.0)
    settings = dict(LAYOUT_SETTINGS, time_limit_s=30.0)
    plain = optimize_layout(grav, DEMO_WIDGETS, mesh=obj.mesh, comovement="none", **settings).to_dict()
    aware = optimize_layout(grav, DEMO_WIDGETS, mesh=obj.mesh, comovement="typical", **settings).to_dict()
    judged = midas_report(grav, plain, "typical")
    for w in plain["widgets"]:
        w.update(judged[w["name"]])
    colors = {"ring": "#2ca02c", "little": "#9467bd"}
    fig = plt.figure(figsize=(12, 5.6))
    pts_all = grav.points * 1000
    for k, (lay, title) in enumerate(((plain, "without co-movement (plain)"), (aware, "with co-movement (typical)"))):
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        for f, c in colors.items():
            p = grav.points[grav.finger_mask(f)][::6] * 1000
            ax.scatter(p[:, 0], p[:, 1], p[:, 2], s=0.3, c=c, alpha=0.15)
        for w in lay["widgets"]:
            p = np.asarray(w["position_mm"])
            ax.scatter(*p, s=70, marker="D", c=colors.get(w["finger"], "k"), edgecolors="k")
            ax.text(p[0], p[1], p[2] + 4, w["name"], fontsize=8)
            for e in w["co_moved"]:
                t = np.asarray(e["tip_mm"])
                ax.scatter(*t, s=40, marker="x", c=colors.get(e["finger"], "k"))
                ax.plot(*np.stack([p, t]).T, "--", c="0.4", lw=0.8)
                d = e["to_nearest_other_widget_mm"]
                ax.text(t[0], t[1], t[2] - 5, f"{d:.0f} mm", fontsize=7, color="0.25")
        risk = [w["midas_risk"] for w in lay["widgets"] if w["midas_risk"] is not None]
        ax.set_title(f"{title}\nsmallest co-moved tip to widget: {min(risk):.1f} mm" if risk else title, fontsize=10)
        ax.set_xlabel("x mm")
        ax.set_ylabel("y mm")
        ax.set_zlabel("z mm")
        _axes_equal(ax, pts_all)
        ax.view_init(elev=20, azim=-60)
    fig.suptitle(
        "Fork, writing tripod: ring (green) and little (purple) free; diamonds = widgets, "
        "x = co-moved fingertips (min spacing 15 mm + 6 mm radius)",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(out / "comovement-fork.png", dpi=110)
    plt.close(fig)


def pinch_figure(out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from grav_design.hand import get_hand
    from grav_design.hand.names import FINGERS
    from grav_design.simulate import simulate

    g = SimpleNamespace(
        hand=get_hand("adult-male-50"),
        object=None,
        wrist_pose=np.eye(4),
        angles=np.zeros(21),
        free_fingers=tuple(FINGERS),
        roles={f: "free" for f in FINGERS},
        template=None,
    )
    grav = simulate(g, fingers=["thumb", "index"], step_deg=5.0, elements=("pad",), opposition=["thumb:index"])
    m = grav.opposition_mask("thumb:index")
    fig = plt.figure(figsize=(7.5, 6.2))
    ax = fig.add_subplot(1, 1, 1, projection="3d")
    p = grav.points[m] * 1000
    centre, half = p.mean(axis=0), 35.0  # a 70 mm box around the targets
    for f, c in (("thumb", "#d62728"), ("index", "#1f77b4")):
        q = grav.points[grav.finger_mask(f)] * 1000
        q = q[np.all(np.abs(q - centre) < half, axis=1)][::3]
        ax.scatter(q[:, 0], q[:, 1], q[:, 2], s=0.6, c=c, alpha=0.25, label=f"{f} pad (reachable)")
    sc = ax.scatter(p[:, 0], p[:, 1], p[:, 2], s=22, c=grav.cost[m], cmap="viridis", edgecolors="k", linewidths=0.3)
    fig.colorbar(sc, ax=ax, shrink=0.6, pad=0.1, label="combined cost, deg (thumb + index)")
    ax.set_title(
        f"Free hand, 5 deg: {int(m.sum())} thumb:index pinch targets\n(pads within 1.5 mm, pulps pressed <= 1 mm each)",
        fontsize=10,
    )
    ax.set_xlabel("x mm")
    ax.set_ylabel("y mm")
    ax.set_zlabel("z mm")
    ax.legend(loc="upper left", markerscale=20, fontsize=8)
    _axes_equal(ax, np.stack([centre - half, centre + half]))
    ax.view_init(elev=15, azim=-35)
    fig.tight_layout()
    fig.savefig(out / "pinch-free-hand.png", dpi=110)
    plt.close(fig)


def _free_hand():
    from grav_design.hand import get_hand
    from grav_design.hand.names import FINGERS

    return SimpleNamespace(
        hand=get_hand("adult-male-50"),
        object=None,
        wrist_pose=np.eye(4),
        angles=np.zeros(21),
        free_fingers=tuple(FINGERS),
        roles={f: "free" for f in FINGERS},
        template=None,
    )


def _capsule_mesh(a, b, r, n=14):
    """Surface of one capsule (cylinder + two hemispheres) as x, y, z grids, mm."""
    ax = b - a
    L = float(np.linalg.norm(ax))
    z = ax / L if L > 0 else np.array([0.0, 0.0, 1.0])
    x = np.cross(z, [1.0, 0.0, 0.0] if abs(z[0]) < 0.9 else [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    u = np.linspace(0, 2 * np.pi, 2 * n)
    v = np.concatenate([np.linspace(-np.pi / 2, 0, n), np.linspace(0, np.pi / 2, n)])
    U, V = np.meshgrid(u, v)
    base = np.where((np.arange(len(v)) >= n)[:, None, None], b, a)  # lower half at a, upper at b
    P = base + r * (
        np.cos(V)[..., None] * (np.cos(U)[..., None] * x + np.sin(U)[..., None] * y) + np.sin(V)[..., None] * z
    )
    return P[..., 0], P[..., 1], P[..., 2]


def pinch_little_figure(out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from grav_design.hand.names import FINGER_DOFS
    from grav_design.simulate import simulate

    g = _free_hand()
    hand = g.hand
    grav = simulate(g, fingers=["thumb", "little"], step_deg=5.0, elements=("pad",), opposition=["thumb:little"])
    m = grav.opposition_mask("thumb:little")
    meta = grav.metadata["opposition"]["thumb:little"]
    p = grav.points[m] * 1000
    fig = plt.figure(figsize=(18.5, 6.0))
    ax = fig.add_subplot(1, 3, 1, projection="3d")
    centre, half = p.mean(axis=0), 40.0
    for f, c in (("thumb", "#d62728"), ("little", "#9467bd")):
        q = grav.points[grav.finger_mask(f)] * 1000
        q = q[np.all(np.abs(q - centre) < half, axis=1)][::2]
        ax.scatter(q[:, 0], q[:, 1], q[:, 2], s=0.8, c=c, alpha=0.3, label=f"{f} pad (reachable)")
    sc = ax.scatter(p[:, 0], p[:, 1], p[:, 2], s=70, c=grav.cost[m], cmap="viridis", edgecolors="k", linewidths=0.6)
    fig.colorbar(sc, ax=ax, shrink=0.5, pad=0.12, label="combined cost, deg (thumb + little)")
    ax.set_title(
        f"Free hand, 5 deg: {int(m.sum())} thumb:little pinch targets\n{meta['pad_pairs_checked']:,} pad "
        f"pairs within {meta['tolerance_mm']:g} mm; {meta['pad_pairs_touching']} with each pulp\n"
        f"pressed <= {meta['pulp_overlap_mm'] / 2:g} mm and no bone overlap",
        fontsize=9,
    )
    ax.set_xlabel("x mm (radial)")
    ax.set_ylabel("y mm (dorsal)")
    ax.set_zlabel("z mm (distal)")
    ax.legend(loc="upper left", markerscale=12, fontsize=8)
    _axes_equal(ax, np.stack([centre - half, centre + half]))
    ax.view_init(elev=15, azim=-35)

    # the cheapest target's two configurations, as capsules
    k = np.flatnonzero(m)[int(np.argmin(grav.cost[m]))]
    q = grav.joint_angles[k].astype(np.float64)
    ax2 = fig.add_subplot(1, 3, 2, projection="3d")
    pads, tips = {}, {}
    for f, c in (("thumb", "#d62728"), ("little", "#9467bd")):
        caps = hand.finger_capsules(f, q[FINGER_DOFS[f]])
        for s_ in range(len(caps.radius)):
            X, Y, Z = _capsule_mesh(caps.a[0, s_] * 1000, caps.b[0, s_] * 1000, caps.radius[s_] * 1000)
            last = s_ == len(caps.radius) - 1
            ax2.plot_wireframe(X, Y, Z, color=c, linewidth=0.5 if last else 0.25, alpha=0.8 if last else 0.3)
        pads[f] = hand.finger_elements(f, q[FINGER_DOFS[f]], ("pad",))["pad"] * 1000
        tips[f] = (caps.b[0, -1] * 1000, caps.radius[-1] * 1000)
        ax2.scatter(*pads[f], s=50, c=c, edgecolors="k", label=f"{f} pad point", depthshade=False)
    ax2.scatter(
        *grav.points[k] * 1000, s=110, marker="*", c="gold", edgecolors="k", label="pinch target", depthshade=False
    )
    gap = np.linalg.norm(pads["thumb"] - pads["little"])
    (ct, rt), (cl, rl) = tips["thumb"], tips["little"]
    overlap = rt + rl - np.linalg.norm(ct - cl)
    deg = np.degrees(q)
    ax2.set_title(
        f"cheapest target ({grav.cost[k]:.0f} deg): the two digits as capsules\n"
        f"thumb CMC flex {deg[0]:.0f} / abd {deg[1]:.0f}, MCP {deg[2]:.0f}, IP {deg[4]:.0f} deg\n"
        f"little MCP {deg[17]:.0f} / abd {deg[18]:.0f}, PIP {deg[19]:.0f}, DIP {deg[20]:.0f} deg",
        fontsize=9,
    )
    mid = 0.5 * (pads["thumb"] + pads["little"])
    _axes_equal(ax2, np.stack([mid - 30, mid + 30]))
    ax2.view_init(elev=12, azim=-60)
    ax2.set_xlabel("x mm")
    ax2.set_ylabel("y mm")
    ax2.set_zlabel("z mm")
    ax2.legend(loc="upper left", fontsize=8)

    # the section through both tip centres and the target: circles = the rigid tip spheres
    ax3 = fig.add_subplot(1, 3, 3)
    e1 = (cl - ct) / np.linalg.norm(cl - ct)
    w = mid - ct - ((mid - ct) @ e1) * e1
    e2 = w / np.linalg.norm(w) if np.linalg.norm(w) > 1e-9 else np.cross(e1, [0.0, 0.0, 1.0])
    e2 /= np.linalg.norm(e2)

    def uv(x):
        return np.array([(x - ct) @ e1, (x - ct) @ e2])

    t = np.linspace(0, 2 * np.pi, 400)
    for (c3, r), f, col in (((ct, rt), "thumb", "#d62728"), ((cl, rl), "little", "#9467bd")):
        c2 = uv(c3)
        ax3.plot(c2[0] + r * np.cos(t), c2[1] + r * np.sin(t), c=col, lw=1.5, label=f"{f} tip sphere, r = {r:.1f} mm")
        ax3.scatter(*c2, c=col, s=12)
        ax3.scatter(*uv(pads[f]), c=col, s=60, edgecolors="k", zorder=3)
        ax3.annotate(
            f"{f} pad",
            uv(pads[f]),
            textcoords="offset points",
            xytext=(8, -14 if f == "thumb" else 8),
            fontsize=8,
            color=col,
        )
    ax3.scatter(*uv(grav.points[k] * 1000), marker="*", s=140, c="gold", edgecolors="k", zorder=4, label="pinch target")
    ax3.set_aspect("equal")
    ax3.set_xlabel("mm along the line between the tip centres")
    ax3.set_ylabel("mm, towards the pads")
    ax3.set_title(
        f"section through both tip centres and the target:\npads {gap:.2f} mm apart (tolerance "
        f"{meta['tolerance_mm']:g} mm); the rigid spheres overlap {overlap:.2f} mm\n= both pulps pressed "
        f"{overlap / 2:.2f} mm (allowed {meta['pulp_overlap_mm'] / 2:g} mm each)",
        fontsize=9,
    )
    ax3.legend(loc="lower left", fontsize=8)
    ax3.grid(alpha=0.3)
    fig.tight_layout(w_pad=5)
    fig.savefig(out / "pinch-thumb-little.png", dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "images")
    ap.add_argument("--pinch-only", action="store_true", help="only the pinch-target picture")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    if not args.pinch_only:
        fork_figure(args.out)
    pinch_figure(args.out)
    pinch_little_figure(args.out)
    names = ([] if args.pinch_only else ["comovement-fork.png"]) + ["pinch-free-hand.png", "pinch-thumb-little.png"]
    print("wrote " + ", ".join(str(args.out / n) for n in names))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
