"""The reproduction's figures as a reader sees them: equal aspect in S, no ±180° jumps, sizes to read."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from dummyarm.reproduce import figures


def _paths(n: int = 400) -> dict:
    t = np.linspace(0.0, 20.0, n)
    lift = np.linspace(0.0, np.radians(100.0), n)
    elbow = np.column_stack([-200.0 + 300.0 * np.cos(lift * 0.3), 300.0 * np.sin(lift * 0.3)])
    psi = lift + 0.5
    x, z = elbow[:, 0] + 200.0 * np.cos(psi), elbow[:, 1] + 200.0 * np.sin(psi)
    # an estimator's joint angle that runs past 180 deg, wrapped into (-180, 180] as atan2 gives it
    q_wrapped = np.angle(np.exp(1j * (np.radians(150.0) + lift)))
    estimate = {
        "elbow_xz_mm": elbow.tolist(),
        "q1_rad": q_wrapped.tolist(),
        "q2_rad": (q_wrapped * 0 + 0.3).tolist(),
        "shoulder_xz_mm": [-500.0, 0.0],
    }
    return {
        "t_s": t.tolist(),
        "x_mm": x.tolist(),
        "z_mm": z.tolist(),
        "y_t_s": t.tolist(),
        "y_mm": np.zeros(n).tolist(),
        "psi_rad": psi.tolist(),
        "truth_elbow_xz_mm": elbow.tolist(),
        "truth_q1_rad": (lift * 0.3).tolist(),
        "truth_q2_rad": (psi - lift * 0.3).tolist(),
        "shoulder_xz_mm": [-500.0, 0.0],
        "estimates": {"ht": estimate, "ls": estimate},
    }


def test_fig6_draws_every_path_at_equal_aspect():
    p = _paths()
    with plt.rc_context(figures.STYLE):
        fig = figures.make_fig6([(e, 300.0, 200.0, p) for e in range(1, 7)])
    fig.canvas.draw()
    for ax in fig.axes:
        origin, dx, dz = ax.transData.transform([[0.0, 0.0], [100.0, 0.0], [0.0, 100.0]])
        px_per_mm_x, px_per_mm_z = (dx - origin)[0] / 100.0, (dz - origin)[1] / 100.0
        assert abs(px_per_mm_x / px_per_mm_z - 1.0) < 1e-6, ax.get_title()


def test_fig5_unwraps_joint_angles_and_keeps_nan_gaps():
    p = _paths()
    fig = figures.make_fig5(p)
    joints = fig.axes[1]
    for line in joints.get_lines():
        y = np.asarray(line.get_ydata(), float)
        steps = np.abs(np.diff(y[np.isfinite(y)]))
        assert steps.size and steps.max() < 30.0, line.get_label()  # no jump across the plot
    [ls] = [ln for ln in joints.get_lines() if ln.get_label() == "q_h1 LS"]
    ls_deg = np.asarray(ls.get_ydata(), float)
    assert ls_deg.max() > 180.0 and np.isfinite(ls_deg).all()  # past 180 deg, drawn on
    with_gap = figures.unwrap_deg([3.0, np.nan, -3.0, 3.1])
    assert np.isnan(with_gap[1]) and abs(with_gap[2] - np.degrees(2 * np.pi - 3.0)) < 1e-9


def test_each_figure_is_written_as_png_and_svg_with_readable_text(tmp_path):
    p = _paths()
    written = figures.fig4(p, tmp_path / "fig4.png")
    assert [f.name for f in written] == ["fig4.png", "fig4.svg"]
    svg = (tmp_path / "fig4.svg").read_text()
    assert "<svg" in svg and "time (s)" in svg  # text kept as text
    assert figures.STYLE["font.size"] >= 10 and figures.STYLE["legend.fontsize"] >= 9
