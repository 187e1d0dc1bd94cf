"""Draw docs/system.svg: the closed loop, the faults, the diagnosers, the dataset and the analyser.

    python docs/tools/system_figure.py [--png PREVIEW.png]

Uses matplotlib's object API (no pyplot, so no backend is selected or changed). The text is
stored as outlines, so the figure looks the same in every viewer; :func:`overlaps` checks that no
two pieces of text overlap and that every text stays inside its box.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import FancyArrowPatch, FancyBboxPatch

OUT = Path(__file__).resolve().parents[1] / "system.svg"

# colours: loop blocks, faults, diagnosers, data pipeline
BLUE, RED, GREEN, GREY = "#dbe8f6", "#f8dcd8", "#dcefd9", "#ececec"
EDGE = "#444444"

#: (key, x, y, width, height, colour, title, body lines), in axes units of a 100 x 60 canvas
BOXES = (
    ("ref", 1, 42.5, 11.5, 10, GREY, "Reference",
     ("q_d(t) and its", "derivatives:", "ch4, ch5 sine;", "ch6 smooth, multistep")),
    ("ctrl", 15.5, 41.25, 23.5, 12.5, BLUE, "Controller (T_s = 0.1-0.2 ms)",
     ("ch4  SOED + FBL + adaptive ISM + TDE;", "       PID; BCTDE", "ch5  BLF command-filtered backstepping",
      "       + 2 NDOs + LOE reconfiguration; C1; C2", "ch6  DSC + 2 ESOs + NUIO position",
      "       reconfiguration; DSESO; DSNUIO")),
    ("act", 42, 43.5, 16, 8, RED, "Actuator faults", ("saturation ±10 V, then", "u_f = ν(t) u + ζ_u(t)")),
    ("plant", 62, 41.25, 18, 12.5, BLUE, "Plant (3.1)-(3.6)",
     ("servo valve + double-rod cylinder", "state y, ẏ, P_L; RK4, h = 0.1 ms", "leakage fault C_t(t) (3.8)-(3.9)",
      "friction, load, flow disturbance,", "parameter mismatch")),
    ("sens", 83, 41.25, 16, 12.5, RED, "Sensors",
     ("y_i = Q(x_i + f_si + n_i)", "noise n_i, quantiser Q", "sensor faults f_si:", "ḟ = d_s f + θ(t)  (6.2)")),
    ("diag", 42, 27, 38, 8, GREEN, "In-loop diagnosers",
     ("FDTDE residual δ̂ (4.13)-(4.16) · NDO bias residual, RLS LOE estimate ν̂",
      "NUIO bank f̂_s1..3 (6.3)-(6.15), isolation · ESO disturbance estimates φ̂₁, φ̂₂")),
    ("camp", 1, 4, 17, 12, GREY, "Campaign (TOML)",
     ("base scenario, sweeps,", "fault classes, splits,", "one root seed")),
    ("gen", 22, 4, 19, 12, BLUE, "ehadata generate",
     ("batched compiled runs,", "N workers or Dask,", "atomic shards, resume,", "same bits for any N")),
    ("data", 45, 4, 22, 12, GREY, "Dataset (HDF5 / netCDF-4)",
     ("signals by group: states, command,", "measurements, reference, diagnoser", "outputs; per-sample ground truth;",
      "per-run labels, splits")),
    ("ana", 71, 2.5, 28, 15, GREEN, "Offline analyser",
     ("diagnosers fit on training runs:", "model-based FDTDE, EKF/UKF; learned", "PCA, iForest, RF, MiniRocket;",
      "NUIO / ESO / NDO replays; stored", "in-loop NDO / LOE / NUIO outputs;", "delay, false alarms, isolation, ROC")),
)

#: (from, to, label, start side, end side, label offset (dx, dy))
ARROWS = (
    ("ref", "ctrl", "", "right", "left", (0, 0)),
    ("ctrl", "act", "u", "right", "left", (0, 1.3)),
    ("act", "plant", "u_f", "right", "left", (0, 1.3)),
    ("plant", "sens", "x", "right", "left", (0, 1.3)),
)


def _anchor(box, side):
    _, x, y, w, h = box[:5]
    return {"left": (x, y + h / 2), "right": (x + w, y + h / 2), "top": (x + w / 2, y + h),
            "bottom": (x + w / 2, y)}[side]


def _arrow(ax, start, end, *, rad=0.0, label="", at=None, color=EDGE):
    ax.add_patch(FancyArrowPatch(start, end, arrowstyle="-|>", mutation_scale=11, lw=1.1, color=color,
                                 connectionstyle=f"arc3,rad={rad}", shrinkA=0, shrinkB=0))
    if label:
        x, y = at if at is not None else ((start[0] + end[0]) / 2, (start[1] + end[1]) / 2)
        ax.text(x, y, label, ha="center", va="bottom", fontsize=8.5, style="italic", gid="label")


def build() -> Figure:
    """The figure (not yet saved)."""
    fig = Figure(figsize=(12.0, 7.2))
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
    ax.set_xlim(0, 100)
    ax.set_ylim(0, 60)
    ax.axis("off")
    # the two regions
    for (y, h, title) in ((24, 35, "Closed loop: one scenario, simulated by the compiled batched simulator"),
                          (1, 21, "Datasets and offline evaluation")):
        ax.add_patch(FancyBboxPatch((0.3, y), 99.4, h, boxstyle="round,pad=0,rounding_size=0.8",
                                    fc="none", ec="#9a9a9a", lw=0.8, ls="--"))
        ax.text(1.2, y + h - 0.8, title, ha="left", va="top", fontsize=9.5, color="#555555", gid="region")
    boxes = {}
    for key, x, y, w, h, colour, title, lines in BOXES:
        boxes[key] = (key, x, y, w, h)
        ax.add_patch(FancyBboxPatch((x, y), w, h, boxstyle="round,pad=0,rounding_size=0.6",
                                    fc=colour, ec=EDGE, lw=1.0, gid=f"box:{key}"))
        ax.text(x + w / 2, y + h - 1.0, title, ha="center", va="top", fontsize=9.5, weight="bold",
                gid=f"text:{key}")
        left = key == "ctrl"  # the controller's list reads better aligned on the chapter labels
        ax.text(x + 1.2 if left else x + w / 2, y + h - 3.4, "\n".join(lines), ha="left" if left else "center",
                va="top", fontsize=8.2, linespacing=1.35, gid=f"text:{key}")
    for a, b, label, sa, sb, (dx, dy) in ARROWS:
        start, end = _anchor(boxes[a], sa), _anchor(boxes[b], sb)
        _arrow(ax, start, end, label=label, at=((start[0] + end[0]) / 2 + dx, start[1] + dy - 1.0))
    # measurements back to the controller (over the top) and into the diagnosers
    y_top = 57.0
    sx, sy = _anchor(boxes["sens"], "top")
    cx, cy = _anchor(boxes["ctrl"], "top")
    ax.plot([sx, sx, cx], [sy, y_top, y_top], color=EDGE, lw=1.1)
    _arrow(ax, (cx, y_top), (cx, cy))
    ax.text((sx + cx) / 2, y_top + 0.3, "measurements y (position, velocity, load pressure)", ha="center",
            va="bottom", fontsize=8.5, style="italic", gid="label")
    dx_, dy_ = _anchor(boxes["diag"], "right")
    ax.plot([sx, sx], [41.25, dy_], color=EDGE, lw=1.1)
    _arrow(ax, (sx, dy_), (dx_, dy_))
    # the command into the diagnosers, estimates and alarms back to the controller
    ux = 40.5
    ax.plot([ux, ux], [47.5, 31.5], color=EDGE, lw=1.1, ls=":")
    _arrow(ax, (ux, 31.5), (42, 31.5), color=EDGE)
    ax.text(ux - 0.6, 33.2, "u", ha="right", va="center", fontsize=8.5, style="italic", gid="label")
    ctrl_x = _anchor(boxes["ctrl"], "bottom")[0]
    ax.plot([42, ctrl_x], [29.0, 29.0], color=EDGE, lw=1.1)
    _arrow(ax, (ctrl_x, 29.0), (ctrl_x, 41.25))
    ax.text(ctrl_x + 1.0, 30.0, "estimates, alarms\n(reconfiguration)", ha="left", va="bottom", fontsize=8,
            style="italic", gid="label", linespacing=1.2)
    # the data pipeline
    for a, b in (("camp", "gen"), ("gen", "data"), ("data", "ana")):
        _arrow(ax, _anchor(boxes[a], "right"), _anchor(boxes[b], "left"))
    gx, gy = _anchor(boxes["gen"], "top")
    ax.plot([gx, gx], [gy, 24.0], color="#777777", lw=1.0, ls="--")
    ax.text(gx + 0.8, gy + 1.0, "many runs of the loop above", ha="left", va="bottom", fontsize=8,
            style="italic", color="#555555", gid="label")
    return fig


#: Clearance [pixels at the figure's 100 dpi] required between texts, and between a text and the
#: edge of its box: text widths do not scale exactly with the resolution of the output.
CLEARANCE_PX = 4.0


def overlaps(fig: Figure) -> list[str]:
    """Pairs of texts closer than the clearance, and box texts that come near their box's edge."""
    renderer = fig.canvas.get_renderer()
    ax = fig.axes[0]
    texts = [t for t in ax.texts if t.get_text()]
    extents = [t.get_window_extent(renderer).padded(CLEARANCE_PX / 2) for t in texts]
    problems = []
    for i in range(len(texts)):
        for j in range(i + 1, len(texts)):
            if extents[i].overlaps(extents[j]):
                problems.append(f"{texts[i].get_text()[:30]!r} overlaps {texts[j].get_text()[:30]!r}")
    patches = {p.get_gid(): p for p in ax.patches if p.get_gid()}
    for text, extent in zip(texts, extents):
        gid = text.get_gid() or ""
        if gid.startswith("text:"):
            box = patches[f"box:{gid[5:]}"].get_window_extent(renderer).padded(-CLEARANCE_PX / 2)
            inside = (box.x0 <= extent.x0 and extent.x1 <= box.x1 and box.y0 <= extent.y0
                      and extent.y1 <= box.y1)
            if not inside:
                problems.append(f"{text.get_text()[:30]!r} leaves its box")
    return problems


def write(path: Path = OUT, png: Path | None = None) -> Path:
    """Draw, check and save the figure as SVG (and optionally a PNG preview)."""
    fig = build()
    problems = overlaps(fig)
    if problems:
        raise RuntimeError("system figure: " + "; ".join(problems))
    with matplotlib.rc_context({"svg.hashsalt": "ehadata-system-figure"}):  # the same bytes every time
        fig.savefig(path, format="svg", metadata={"Date": None})
    if png is not None:
        fig.savefig(png, format="png", dpi=110)
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--png", type=Path, default=None, help="also write a PNG preview here")
    parser.add_argument("-o", "--output", type=Path, default=OUT, help=f"SVG file (default {OUT})")
    args = parser.parse_args(argv)
    print(write(args.output, args.png))
    return 0


if __name__ == "__main__":
    sys.exit(main())
