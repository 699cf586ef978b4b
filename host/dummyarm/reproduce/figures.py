"""Figures like the paper's Figs. 4-6 (matplotlib, Agg) and a rerun recording of all six paths.

Each figure is written twice beside each other: PNG (`path`) and SVG (the same name, `.svg`), for
papers and slides. Text is sized for reading at the figure's printed size (STYLE); paths in the
sagittal plane are drawn at equal aspect (1 mm in x is 1 mm in z); joint angles are unwrapped, so
an estimate passing ±180° does not draw a jump across the plot.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

STYLE = {
    "font.size": 11,
    "axes.titlesize": 12,
    "axes.labelsize": 11,
    "legend.fontsize": 9,
    "xtick.labelsize": 10,
    "ytick.labelsize": 10,
    "figure.titlesize": 13,
    "svg.fonttype": "none",  # text stays text in the SVG: searchable, editable
}
FORMATS = ("png", "svg")


def _save(fig: Figure, path: Path) -> list[Path]:
    """Write `fig` as PNG and SVG (path's stem); returns the files."""
    written = []
    for fmt in FORMATS:
        target = Path(path).with_suffix(f".{fmt}")
        fig.savefig(target, dpi=150 if fmt == "png" else None)
        written.append(target)
    plt.close(fig)
    return written


def unwrap_deg(angles_rad: Any) -> np.ndarray:
    """Angles in degrees, unwrapped along the finite samples (NaN, where there is no estimate, stays)."""
    a = np.asarray(angles_rad, float)
    out = np.full(a.shape, np.nan)
    ok = np.isfinite(a)
    out[ok] = np.degrees(np.unwrap(a[ok]))
    return out


def fig4(p: dict[str, Any], path: Path) -> list[Path]:
    """Fig. 4: position and orientation of x_hG over time (in S; y is the deviation from S)."""
    with plt.rc_context(STYLE):
        return _save(make_fig4(p), path)


def make_fig4(p: dict[str, Any]) -> Figure:
    t = np.asarray(p["t_s"])
    fig, (a, b) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    a.plot(t, p["x_mm"], label="x")
    a.plot(p["y_t_s"], p["y_mm"], label="y (off S)")
    a.plot(t, p["z_mm"], label="z")
    a.set_ylabel("position (mm)")
    a.legend(loc="best")
    b.plot(t, unwrap_deg(p["psi_rad"]), label="psi (about the axis normal to S)")
    b.set_ylabel("orientation (deg)")
    b.set_xlabel("time (s)")
    b.legend(loc="best")
    fig.suptitle("Grasp point x_hG during the identification (twin, cf. paper Fig. 4)")
    fig.tight_layout()
    return fig


def fig5(p: dict[str, Any], path: Path) -> list[Path]:
    """Fig. 5: true and estimated elbow (x, z) and joint trajectories over time."""
    with plt.rc_context(STYLE):
        return _save(make_fig5(p), path)


def make_fig5(p: dict[str, Any]) -> Figure:
    t = np.asarray(p["t_s"])
    truth = np.asarray(p["truth_elbow_xz_mm"])
    fig, (a, b) = plt.subplots(2, 1, figsize=(8, 8), sharex=True)
    a.plot(t, truth[:, 0], "k-", label="x true")
    a.plot(t, truth[:, 1], "k-", alpha=0.5, label="z true")
    for method, style in (("ht", "--"), ("ls", ":")):
        e = np.asarray(p["estimates"][method]["elbow_xz_mm"])
        a.plot(t, e[:, 0], "C0" + style, label=f"x {method.upper()}")
        a.plot(t, e[:, 1], "C1" + style, label=f"z {method.upper()}")
    a.set_ylabel("elbow (mm)")
    a.legend(loc="best", ncol=2)
    b.plot(t, unwrap_deg(p["truth_q1_rad"]), "k-", label="q_h1 sensed")
    b.plot(t, unwrap_deg(p["truth_q2_rad"]), "k-", alpha=0.5, label="q_h2 sensed")
    for method, style in (("ht", "--"), ("ls", ":")):
        e = p["estimates"][method]
        b.plot(t, unwrap_deg(e["q1_rad"]), "C0" + style, label=f"q_h1 {method.upper()}")
        b.plot(t, unwrap_deg(e["q2_rad"]), "C1" + style, label=f"q_h2 {method.upper()}")
    q1 = np.asarray(p["truth_q1_rad"])
    lift = np.flatnonzero(q1 > q1[0] + np.radians(0.5))
    if lift.size:
        for ax in (a, b):
            ax.axvspan(t[lift[0]], t[-1], color="g", alpha=0.1)
    b.set_ylabel("joint (deg)")
    b.set_xlabel("time (s)")
    b.legend(loc="best", ncol=2)
    fig.suptitle("Elbow and joints, true vs estimated\n(twin, cf. paper Fig. 5; green: elbow lifting)")
    fig.tight_layout()
    return fig


def fig6(experiments: list[tuple[int, float, float, dict[str, Any]]], path: Path) -> list[Path]:
    """Fig. 6: the six paths in S with true and estimated elbows and shoulders."""
    with plt.rc_context(STYLE):
        return _save(make_fig6(experiments), path)


def make_fig6(experiments: list[tuple[int, float, float, dict[str, Any]]]) -> Figure:
    fig, axes = plt.subplots(2, 3, figsize=(15, 10))
    for ax, (exp, l1, l2, p) in zip(axes.ravel(), experiments, strict=False):
        ax.plot(p["x_mm"], p["z_mm"], "k-", lw=1, label="grasp path")
        truth = np.asarray(p["truth_elbow_xz_mm"])
        ax.plot(truth[::25, 0], truth[::25, 1], "x", color="k", ms=4, label="elbow true")
        ax.plot(*p["shoulder_xz_mm"], "k+", ms=10, label="shoulder true")
        for method, marker, smark in (("ht", "o", "^"), ("ls", "*", "D")):
            e = p["estimates"][method]
            el = np.asarray(e["elbow_xz_mm"])
            ax.plot(el[::25, 0], el[::25, 1], marker, mfc="none", ms=4, label=f"elbow {method.upper()}")
            if all(np.isfinite(e["shoulder_xz_mm"])):
                ax.plot(*e["shoulder_xz_mm"], smark, ms=7, label=f"shoulder {method.upper()}")
        ax.set_title(f"exp {exp}: l_h1 {l1:g}, l_h2 {l2:g} mm")
        # "datalim": every panel keeps its size and widens its limits instead, so 1 mm is as long
        # in x as in z in all six
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x (mm)")
        ax.set_ylabel("z (mm)")
    handles, labels = axes.ravel()[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=4)
    fig.suptitle("Paths in the sagittal plane (twin, cf. paper Fig. 6)")
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    return fig


def rerun_recording(experiments: list[tuple[int, float, float, dict[str, Any]]], path: Path) -> None:
    """One .rrd with every experiment's grasp path, true and estimated elbow paths, over time."""
    import rerun as rr

    rec = rr.RecordingStream("dummyarm_reproduce")
    rec.save(str(path))
    for exp, _, _, p in experiments:
        base = f"exp{exp}"
        rec.log(f"{base}/grasp_path", rr.LineStrips2D([np.column_stack([p["x_mm"], p["z_mm"]])]), static=True)
        rec.log(f"{base}/elbow_true", rr.LineStrips2D([np.asarray(p["truth_elbow_xz_mm"])]), static=True)
        for method in ("ht", "ls", "fit"):
            el = np.asarray(p["estimates"][method]["elbow_xz_mm"])
            rec.log(
                f"{base}/elbow_{method}", rr.LineStrips2D([el[np.all(np.isfinite(el), axis=1)]]), static=True
            )
        rec.log(f"{base}/shoulder_true", rr.Points2D([p["shoulder_xz_mm"]], radii=4.0), static=True)
        t = np.asarray(p["t_s"])
        for i in range(0, len(t), 10):
            rec.set_time("t", duration=float(t[i]))
            rec.log(f"{base}/grasp", rr.Points2D([[p["x_mm"][i], p["z_mm"][i]]], radii=3.0))
    rec.flush()
