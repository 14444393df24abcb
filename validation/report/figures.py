"""Figures every command shares, drawn with matplotlib's Agg backend (no display): the paper's
eight panels of a run, and the one way a figure is titled, saved and closed."""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

PANELS = [  # (title, y label, function of a run, in display units)
    ("Trajectory", "Z [m]", None),
    ("Pendulum angle beta", "beta [deg]", lambda r: np.degrees(r["beta"])),
    ("Wobble theta", "theta [deg]", lambda r: np.degrees(r["theta"])),
    ("Wobble rate theta_dot", "theta_dot [deg/s]", lambda r: np.degrees(r["theta_dot"])),
    ("Precession phi", "phi [deg]", lambda r: np.degrees(r["phi"])),
    ("Precession rate phi_dot", "phi_dot [deg/s]", lambda r: np.degrees(r["phi_dot"])),
    ("Pendulum vs vertical theta + beta", "theta + beta [deg]",
     lambda r: np.degrees(r["theta"] + r["beta"])),
    ("Forward spin rate psi_dot", "psi_dot [rad/s]", lambda r: r["psi_dot"]),
]


def eight_panels(runs: dict, path, title: str = "") -> None:
    """runs: {label: Trajectory} with the states."""
    fig, axes = plt.subplots(4, 2, figsize=(11, 12), constrained_layout=True)
    for ax, (name, ylabel, fn) in zip(axes.flat, PANELS):
        for label, r in runs.items():
            if fn is None:
                ax.plot(r["X"], r["Z"], label=label)
                ax.set_xlabel("X [m]")
                ax.set_aspect("equal", adjustable="datalim")
            else:
                ax.plot(r["time"], fn(r), label=label)
                ax.set_xlabel("t [s]")
        ax.set_title(name)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
    if len(runs) > 1:
        axes.flat[0].legend()
    save(fig, path, title)


def save(fig, path, title: str = "") -> None:
    """Title (if any), write at the reports' resolution and close: a figure left open leaks."""
    if title:
        fig.suptitle(title)
    fig.savefig(path, dpi=110)
    plt.close(fig)
