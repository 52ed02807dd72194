"""Figures and key numbers of the analytical hard-magnetic elastica (Wang et al., Figs. 6, 9, 10).

Run ``python -m scenes.analytic_figures [--plot DIR] [--json PATH] [--quiet]``.  PNGs go to
``--plot DIR`` (default ``out/analytic/``):

* ``fig6_tip_vs_load.png``: tip angle and ``delta_y/L`` versus ``LAMBDA = MBAL^2/(EI)``
  for ``phi = 30 ... 180 deg`` (Fig. 6);
* ``fig9_workspace.png``: (a) the ``phi = 180 deg`` trajectory with the deformed rods at
  ``(MB/G)(L/D)^2 = 0.53, 0.87, 6.00``; (b) trajectories for ``phi = 60 ... 180 deg`` and
  the shaded reachable region (Fig. 9);
* ``fig10_inverse.png``: (a) the slope -1 line through the workspace with the targets
  Q1-Q3; (b) ``delta_y/L`` versus ``(MB/G)(L/D)^2`` for the three field angles (Fig. 10).

Pure NumPy/SciPy (:mod:`analytic`); ``--device`` is accepted and ignored.
"""

from __future__ import annotations

import math
import os
import time

import numpy as np

import analytic as an
from scenes.common import create_parser, plot_path, print_table, run_scene, write_json

# Sec. 3.1/3.3 material and beam (Zhao et al. 2019): G = 303 kPa, M = 114 kA/m, L/C = 20.5
SHEAR_MODULUS = 303e3  # Pa
MAGNETIZATION = 114e3  # A/m. The paper (Sec. 3.1) prints M = 144 kA/m, a typo: Zhao et al., JMPS 2019, whose samples it uses,
# print |Br| = 0.143 T, i.e. M = Br/mu0 = 114 kA/m, and 114 kA/m is what gives the paper's own buckling
# field of 3.9 mT (eq. 59 with G = 303 kPa, E = 3G, L/C = 20.5: B_cr = 0.0014678 G/M = 3.90 mT; 144 kA/m
# would give 3.09 mT).
LENGTH_OVER_THICKNESS = 20.5
# Fig. 10 targets as printed in Sec. 4.2: Q1 (-0.5, 0.5) at phi = 180 deg, Q2 (-0.55, 0.55)
# at phi = 165 deg, Q3 (-0.6, 0.6); fields (MB/G)(L/D)^2 = 2.96, 4.71, 12.71.
PAPER_Q = {"Q1": ((-0.5, 0.5), 180.0, 2.96), "Q2": ((-0.55, 0.55), 165.0, 4.71), "Q3": ((-0.6, 0.6), None, 12.71)}
# Workspace cap used for Figs. 9b/10: the largest field quoted in Sec. 4.2, (MB/G)(L/D)^2 = 12.71
FIELD_CAP = 12.71


def _circ_field(load: float) -> float:
    """``(MB/G)(L/D)^2`` for a circular rod with ``E = 3G`` (``LAMBDA = (16/3)(MB/G)(L/D)^2``)."""
    return an.mb_over_g_from_load(load, 1.0, "circular")


def _circ_load(field: float) -> float:
    return an.load_from_mb_over_g(field, 1.0, "circular")


def _envelope_crossing(direction: float, max_load: float) -> tuple[float, float, float]:
    """Where the iso-load curve ``tip(phi, max_load)`` meets the ray at ``direction``: ``(phi, x, y)``."""
    from scipy.optimize import brentq

    def side(phi: float) -> float:
        x, y = an.tip_position(phi, max_load)
        return math.atan2(y, x) - direction

    phi = brentq(side, direction + 1e-9, math.pi, xtol=1e-14)
    x, y = an.tip_position(phi, max_load)
    return phi, x, y


def key_numbers(magnetization: float = MAGNETIZATION) -> dict:
    """Critical load/field (eqs. 58-59), stretch (eq. 55), Fig. 9 and Fig. 10 checks."""
    out: dict = {}
    out["critical_load"] = an.critical_load()
    mbg_cr = an.critical_mb_over_g_rectangular(LENGTH_OVER_THICKNESS)
    out["critical_mb_over_g_LC20.5"] = mbg_cr
    # SI: any rectangle W x C with L = 20.5 C, E = 3G (B_cr does not depend on W, C).
    c, w = 1e-3, 5e-3
    b_cr = an.critical_field(magnetization, 3.0 * SHEAR_MODULUS, w * c**3 / 12.0, w * c, LENGTH_OVER_THICKNESS * c)
    out["magnetization_A_per_m"] = magnetization
    out["critical_field_T"] = b_cr
    out["critical_field_paper_T"] = 3.9e-3  # printed in Sec. 3.3: eq. 59 with M = 114 kA/m (see MAGNETIZATION)
    out["stretch_at_mb_over_g_0.02"] = an.uniaxial_stretch(0.02)
    fig9 = {}
    for deg in (60.0, 120.0):
        fig9[f"field_for_theta_{deg:.0f}deg"] = _circ_field(an.load_for_tip_angle(math.pi, math.radians(deg)))
    for field in (0.53, 0.87, 6.00):
        fig9[f"theta_deg_at_field_{field:.2f}"] = math.degrees(an.tip_angle(math.pi, _circ_load(field)))
    out["fig9"] = fig9

    cap = _circ_load(FIELD_CAP)
    direction = 0.75 * math.pi  # slope -1
    fig10 = {"field_cap": FIELD_CAP}
    # Q1: the slope -1 ray meets the phi = pi (inner) trajectory
    x1, y1, lam1 = _inner_crossing(direction)
    fig10["Q1"] = {"xy": (x1, y1), "phi_deg": 180.0, "field": _circ_field(lam1)}
    # Q2: the printed target
    q2_sols = an.inverse(PAPER_Q["Q2"][0])
    fig10["Q2"] = {
        "xy": PAPER_Q["Q2"][0],
        "solutions": [{"phi_deg": math.degrees(p), "field": _circ_field(lam)} for p, lam in q2_sols],
    }
    # Q3: the slope -1 ray meets the capped outer envelope
    phi3, x3, y3 = _envelope_crossing(direction, cap)
    fig10["Q3"] = {"xy": (x3, y3), "phi_deg": math.degrees(phi3), "field": FIELD_CAP}
    q3_exact = an.inverse(PAPER_Q["Q3"][0])
    fig10["Q3_printed_target"] = {
        "xy": PAPER_Q["Q3"][0],
        "solutions": [{"phi_deg": math.degrees(p), "field": _circ_field(lam)} for p, lam in q3_exact],
    }
    q1_exact = an.inverse(PAPER_Q["Q1"][0])
    fig10["Q1_printed_target"] = {
        "xy": PAPER_Q["Q1"][0],
        "solutions": [{"phi_deg": math.degrees(p), "field": _circ_field(lam)} for p, lam in q1_exact],
    }
    out["fig10"] = fig10

    n = 2000
    loads = np.linspace(0.1, 100.0, n)
    t0 = time.perf_counter()
    for lam in loads:
        an.tip_angle(0.5 * math.pi, float(lam))
    out["tip_angle_call_us"] = (time.perf_counter() - t0) / n * 1e6
    return out


def _inner_crossing(direction: float) -> tuple[float, float, float]:
    """Where the ``phi = pi`` trajectory meets the ray at ``direction``: ``(x, y, LAMBDA)``."""
    from scipy.optimize import brentq

    def side(theta_l: float) -> float:
        x, y = an.tip_position_from_angle(math.pi, theta_l)
        return math.atan2(y, x) - direction

    th = brentq(side, 1e-6, math.pi - 1e-9, xtol=1e-15)
    x, y = an.tip_position_from_angle(math.pi, th)
    return float(x), float(y), float(an.load_for_tip_angle(math.pi, th))


def plot_fig6(path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    loads = np.linspace(0.0, 30.0, 301)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for deg in range(30, 181, 30):
        phi = math.radians(deg)
        th = an.tip_angle(phi, loads)
        _, dy = an.tip_position(phi, loads)
        axes[0].plot(loads, np.degrees(th), label=f"$\\varphi$ = {deg}°")
        axes[1].plot(loads, dy, label=f"$\\varphi$ = {deg}°")
    for ax in axes:
        ax.axvline(an.critical_load(), color="0.6", lw=0.8, ls=":")
        ax.set_xlabel(r"$MBAL^2/EI$")
        ax.set_xlim(0, 30)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel(r"$\theta_L$ (deg)")
    axes[0].set_ylim(0, 180)
    axes[0].set_yticks(range(0, 181, 30))
    axes[1].set_ylabel(r"$\delta_y/L$")
    axes[1].set_ylim(0, 1)
    axes[0].legend(fontsize=8, loc="lower right")
    axes[0].set_title("(a) tip angle (eq. 41)")
    axes[1].set_title("(b) tip deflection (eq. 46)")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def _shade_workspace(ax, ws) -> None:
    ax.fill(ws.boundary[:, 0], ws.boundary[:, 1], color="tab:blue", alpha=0.15, lw=0, label="reachable")


def plot_fig9(path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.6))
    arc = np.linspace(0, math.pi, 200)
    # (a) phi = 180 deg trajectory and shapes
    ax = axes[0]
    traj = an.tip_trajectory(math.pi, None, 401)[2]
    ax.plot(traj[:, 0], traj[:, 1], color="tab:red", lw=2, label=r"tip trajectory, $\varphi$ = 180°")
    for field, style in ((0.53, "--"), (0.87, "-."), (6.00, ":")):
        lam = _circ_load(field)
        xy, _ = an.centerline(math.pi, lam, 201)
        th = math.degrees(an.tip_angle(math.pi, lam))
        ax.plot(xy[:, 0], xy[:, 1], "k" + style, lw=1.2, label=f"$(MB/G)(L/D)^2$ = {field:.2f} ($\\theta_L$ = {th:.1f}°)")
    ax.plot([0, 1], [0, 0], color="0.5", lw=1)
    ax.set_title(r"(a) $\varphi$ = 180°")
    # (b) workspace
    ax = axes[1]
    cap = _circ_load(FIELD_CAP)
    ws = an.workspace_boundary(num_phi=181, max_load=cap, num_points=201, phi_values=np.radians([60, 90, 120, 150, 180]))
    _shade_workspace(ax, ws)
    for p, xy in zip(ws.phi, ws.trajectories):
        full = an.tip_trajectory(float(p), None, 301)[2]
        ax.plot(full[:, 0], full[:, 1], color="0.6", lw=0.8, ls="--")
        ax.plot(xy[:, 0], xy[:, 1], lw=1.8, label=f"$\\varphi$ = {math.degrees(p):.0f}°")
    ax.set_title(f"(b) workspace, $(MB/G)(L/D)^2 \\leq$ {FIELD_CAP}  (dashed: uncapped)")
    for ax in axes:
        ax.plot(np.cos(arc), np.sin(arc), color="0.7", lw=0.8)
        ax.set_aspect("equal")
        ax.set_xlim(-1.05, 1.05)
        ax.set_ylim(-0.05, 1.05)
        ax.set_xlabel(r"$\delta_x/L$")
        ax.set_ylabel(r"$\delta_y/L$")
        ax.legend(fontsize=7, loc="upper left")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def plot_fig10(path: str, numbers: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig10 = numbers["fig10"]
    cap = _circ_load(FIELD_CAP)
    q1, phi1 = fig10["Q1"]["xy"], math.pi
    q2 = fig10["Q2"]["xy"]
    phi2 = math.radians(fig10["Q2"]["solutions"][0]["phi_deg"])
    q3, phi3 = fig10["Q3"]["xy"], math.radians(fig10["Q3"]["phi_deg"])
    points = (("Q1", q1, phi1), ("Q2", q2, phi2), ("Q3", q3, phi3))

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.6))
    ax = axes[0]
    ws = an.workspace_boundary(num_phi=181, max_load=cap, num_points=201, phi_values=[phi1, phi2, phi3])
    _shade_workspace(ax, ws)
    for (name, _, _), xy, p in zip(points, ws.trajectories, ws.phi):
        ax.plot(xy[:, 0], xy[:, 1], lw=1.5, label=f"$\\varphi$ = {math.degrees(p):.1f}° ({name})")
    ax.plot([0, -0.8], [0, 0.8], "k--", lw=1, label="slope -1")
    for name, q, _ in points:
        ax.plot(*q, "ko", ms=5)
        ax.annotate(name, q, textcoords="offset points", xytext=(-24, -4), fontsize=9)
    arc = np.linspace(0, math.pi, 200)
    ax.plot(np.cos(arc), np.sin(arc), color="0.7", lw=0.8)
    ax.set_aspect("equal")
    ax.set_xlim(-1.05, 1.05)
    ax.set_ylim(-0.05, 1.05)
    ax.set_xlabel(r"$\delta_x/L$")
    ax.set_ylabel(r"$\delta_y/L$")
    ax.set_title("(a) field direction from the workspace")
    ax.legend(fontsize=7, loc="upper left")
    ax.grid(alpha=0.3)

    ax = axes[1]
    fields = np.linspace(0.0, 14.0, 400)
    loads = _circ_load(fields)
    for name, q, p in points:
        _, dy = an.tip_position(p, loads)
        line = ax.plot(fields, dy, label=f"$\\varphi$ = {math.degrees(p):.1f}° ({name})")[0]
        sols = an.inverse(q, max_load=cap * (1 + 1e-9))
        lam = min(sols, key=lambda sol: abs(sol[0] - p))[1]
        f = _circ_field(lam)
        ax.plot([f], [q[1]], "o", color=line.get_color())
        ax.annotate(f"{name}: {f:.2f}", (f, q[1]), textcoords="offset points", xytext=(4, 6), fontsize=8)
    ax.set_xlabel(r"$(MB/G)(L/D)^2$")
    ax.set_ylabel(r"$\delta_y/L$")
    ax.set_ylim(0, 1)
    ax.set_title("(b) field strength for the target")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = create_parser(__doc__.splitlines()[0])
    parser.add_argument("--magnetization", type=float, default=MAGNETIZATION,
                        help="M [A/m] of the B_cr figure (Zhao et al. 2019: 114e3; the paper's misprint: 144e3)")
    args = parser.parse_args(argv)
    from warp_rods.validation import check_positive

    check_positive("magnetization", args.magnetization, "A/m")
    if args.plot is not None and args.plot.lower().endswith(".png"):
        raise ValueError(f"--plot must be a directory for this multi-figure scene; got {args.plot!r}")
    plot_dir = args.plot if args.plot is not None else os.path.join("out", "analytic")

    numbers = key_numbers(args.magnetization)
    paths = {
        "fig6": plot_path(plot_dir, "fig6_tip_vs_load.png"),
        "fig9": plot_path(plot_dir, "fig9_workspace.png"),
        "fig10": plot_path(plot_dir, "fig10_inverse.png"),
    }
    plot_fig6(paths["fig6"])
    plot_fig9(paths["fig9"])
    plot_fig10(paths["fig10"], numbers)
    numbers["figures"] = paths

    if not args.quiet:
        f9, f10 = numbers["fig9"], numbers["fig10"]
        rows = [
            ["critical load pi^2/4 (eq. 58)", numbers["critical_load"], "pi^2/4"],
            ["MB_cr/G, L/C = 20.5 (eq. 59)", numbers["critical_mb_over_g_LC20.5"], "0.00147"],
            [f"B_cr [mT], G = 303 kPa, M = {args.magnetization * 1e-3:g} kA/m", numbers["critical_field_T"] * 1e3,
             "3.9 (with M = 114 kA/m)"],
            ["stretch at MB/G = 0.02 (eq. 55)", numbers["stretch_at_mb_over_g_0.02"], "1.0067"],
            ["(MB/G)(L/D)^2 for theta_L = 60 deg", f9["field_for_theta_60deg"], "0.53"],
            ["(MB/G)(L/D)^2 for theta_L = 120 deg", f9["field_for_theta_120deg"], "0.87"],
            ["theta_L [deg] at (MB/G)(L/D)^2 = 6.00", f9["theta_deg_at_field_6.00"], "180 (approx.)"],
            ["Q1 field (phi = 180 on slope -1)", f10["Q1"]["field"], "2.96"],
            ["Q1 x/L, y/L", f"({f10['Q1']['xy'][0]:.4f}, {f10['Q1']['xy'][1]:.4f})", "(-0.5, 0.5)"],
        ]
        for sol in f10["Q2"]["solutions"]:
            rows.append(["Q2 (-0.55, 0.55): phi [deg]", sol["phi_deg"], "165"])
            rows.append(["Q2 (-0.55, 0.55): field", sol["field"], "4.71"])
        rows.append([f"Q3 on the cap-{FIELD_CAP} envelope: x/L, y/L", f"({f10['Q3']['xy'][0]:.4f}, {f10['Q3']['xy'][1]:.4f})", "(-0.6, 0.6)"])
        rows.append(["Q3 envelope phi [deg]", f10["Q3"]["phi_deg"], "-"])
        for sol in f10["Q3_printed_target"]["solutions"]:
            rows.append(["Q3 (-0.6, 0.6): phi [deg], field", f"{sol['phi_deg']:.2f}, {sol['field']:.3f}", "-, 12.71"])
        rows.append(["tip_angle call [us]", numbers["tip_angle_call_us"], "-"])
        print_table(["quantity", "computed", "paper"], rows)
        for name, p in paths.items():
            print(f"wrote {p}")
    write_json(args.json, numbers)
    return 0


if __name__ == "__main__":
    run_scene(main)
