"""Figures of controller evaluations: top-view paths (paper Fig. 16) and outcome bars (Fig. 13/15)."""

from __future__ import annotations

from pathlib import Path

from matplotlib.figure import Figure
import numpy as np  # noqa: E402

COLOURS = {"success": "tab:green", "missed": "tab:red", "emerged": "tab:purple", "timeout": "tab:gray"}
"""Episode outcomes; the paper protocol's episodes cut by the end of a test window are drawn black."""


def paths(episodes: list[dict], out: Path, title: str, gate_width: float = 3.2, max_paths: int = 60) -> Path:
    """Top view in the gate frame (lateral X across, Z along the normal up the page), with
    velocity arrows every second."""
    fig = Figure(figsize=(6.5, 7))
    ax = fig.subplots()
    for e in episodes[:max_paths]:
        p = np.asarray(e["path"])
        v = np.asarray(e["velocity"])
        colour = COLOURS.get(e["outcome"], "k")
        ax.plot(p[:, 0], p[:, 2], color=colour, lw=1, alpha=0.7)
        k = slice(0, len(p), 5)
        ax.quiver(p[k, 0], p[k, 2], v[k, 0], v[k, 2], color=colour, angles="xy", scale_units="xy", scale=2.0,
                  width=0.003, alpha=0.7)
        ax.plot(p[0, 0], p[0, 2], "o", color=colour, ms=3)
    ax.plot([-gate_width / 2, gate_width / 2], [0, 0], color="tab:orange", lw=5, solid_capstyle="butt", label="gate")
    for outcome, colour in COLOURS.items():
        ax.plot([], [], color=colour, label=outcome)
    ax.set_xlabel("lateral X (m)")
    ax.set_ylabel("along the gate normal Z (m)")
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    return out


def outcome_bars(summaries: dict[str, dict], out: Path, title: str = "episode outcomes") -> Path:
    """Stacked bars of success / emerged / missed / timeout share per controller, with q_C."""
    names = list(summaries)
    fig = Figure(figsize=(max(5, 1.2 * len(names) + 2), 4))
    ax = fig.subplots()
    bottom = np.zeros(len(names))
    for key, colour in (("success", "tab:green"), ("emerged", "tab:purple"), ("missed", "tab:red"),
                        ("timeout", "tab:gray")):
        vals = []
        for n in names:
            s = summaries[n]
            total = s["episodes"]
            t = total - s["timeouts"]
            count = {"success": s["q_S"] * t, "emerged": s["q_E"] * t, "missed": s["q_M"] * t,
                     "timeout": s["timeouts"]}[key]
            vals.append(count / total)
        ax.bar(names, vals, bottom=bottom, color=colour, label=key)
        bottom += np.array(vals)
    for i, n in enumerate(names):
        ax.text(i, 1.02, f"q_C {summaries[n]['q_C']:.0%}", ha="center", fontsize=8)
    ax.set_ylim(0, 1.12)
    ax.set_ylabel("share of episodes")
    ax.set_title(title)
    ax.legend(fontsize=8, loc="lower right")
    for label in ax.get_xticklabels():
        label.set_rotation(20)
        label.set_ha("right")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    return out
