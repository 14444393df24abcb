"""The FMU's icon, drawn from the model's geometry at build time (FMI 2 model.png, FMI 3
terminalsAndIcons/icon.png): the robot seen along its drive axle, the hull a circle of radius
R_s, the yoke a bar on the axle through the centre, the pendulum a rod from the axle to its
centre of mass R_p below it and a bob there. The free-yoke model's icon shows the yoke (and
the pendulum hanging from it) pitched by PITCH_DEG about the axle; the paper's yoke is level.

Drawn with matplotlib's Agg canvas (no pyplot, no display); the PNG carries no software or
date metadata. The geometry is the model's default parameters (R_s, R_p of its variable
table), scaled so that the hull fills HULL_FRACTION of the half-width.

The heading controller's icon is a compass dial seen from above: the heading reference phi_ref
(a dashed needle) and the measured heading phi (a solid needle) CONTROLLER_ERROR_DEG behind
it, the error the controller turns the robot through, and the robot's hull at the centre.
"""
from __future__ import annotations

import io
import math

from ..codegen import variables

SIZE_PX = 256
HULL_FRACTION = 0.9     # hull radius / half the icon's width
PITCH_DEG = 25.0        # the free-yoke icon's yoke pitch (illustrative)
COLOURS = {"hull": "#cfe3f5", "hull_edge": "#1f4e79", "yoke": "#7f7f7f", "axle": "#202020",
           "pendulum": "#c0392b", "ground": "#404040", "dial": "#f4f4f4", "reference": "#27ae60",
           "heading": "#1f4e79"}
# the controller's needles: directions in the icon, degrees anticlockwise from up
CONTROLLER_REFERENCE_DEG = -45.0
CONTROLLER_ERROR_DEG = 60.0


def pitch(model: variables.Model) -> float:
    """The yoke pitch the icon shows, rad: 0 for a model without the alpha state."""
    return math.radians(PITCH_DEG) if "alpha" in model.by_name else 0.0


def bob_centre(model: variables.Model) -> tuple[float, float]:
    """The pendulum bob's centre in the icon's axes coordinates (-1..1, y up, hull centre at 0):
    the pendulum hangs along the yoke's -y axis, rotated with the yoke by its pitch."""
    p = model.by_name
    r = HULL_FRACTION * p["R_p"].start / p["R_s"].start
    a = pitch(model)
    return r * math.sin(a), -r * math.cos(a)


def to_pixel(x: float, y: float, size: int = SIZE_PX) -> tuple[int, int]:
    """(row, column) of axes coordinates (x, y) in the PNG."""
    return int((1 - (y + 1) / 2) * size), int((x + 1) / 2 * size)


def needle(angle_deg: float, length: float) -> tuple[float, float]:
    """The tip of a needle from the centre, angle_deg anticlockwise from up."""
    a = math.radians(angle_deg)
    return -length * math.sin(a), length * math.cos(a)


def _canvas(size: int):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    dpi = 100
    fig = Figure(figsize=(size / dpi, size / dpi), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_xlim(-1, 1)
    ax.set_ylim(-1, 1)
    ax.set_aspect("equal")
    ax.axis("off")
    fig.patch.set_alpha(0.0)
    return fig, ax


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=fig.dpi, transparent=True, metadata={"Software": None})
    return buf.getvalue()


def draw(model: variables.Model, size: int = SIZE_PX) -> bytes:
    """The icon as PNG bytes, size x size pixels, transparent outside the drawing."""
    if model.role == "controller":
        return draw_controller(size)
    from matplotlib.patches import Circle, Polygon

    fig, ax = _canvas(size)
    R = HULL_FRACTION
    ax.plot([-1, 1], [-R - 0.02, -R - 0.02], color=COLOURS["ground"], lw=3, solid_capstyle="butt",
            zorder=1)
    ax.add_patch(Circle((0, 0), R, facecolor=COLOURS["hull"], edgecolor=COLOURS["hull_edge"], lw=4,
                        zorder=1))
    a = pitch(model)
    c, s = math.cos(a), math.sin(a)

    def rot(x, y):   # yoke frame -> icon, pitched by a about the axle
        return c * x - s * y, s * x + c * y

    # the yoke: a bar along its x axis, nearly the hull's diameter
    half_len, half_w = 0.8 * R, 0.06
    ax.add_patch(Polygon([rot(-half_len, -half_w), rot(half_len, -half_w), rot(half_len, half_w),
                          rot(-half_len, half_w)], closed=True, facecolor=COLOURS["yoke"],
                         edgecolor=COLOURS["axle"], lw=1.5, zorder=2))
    # the pendulum: rod and bob at R_p along the yoke's -y axis
    bx, by = bob_centre(model)
    ax.plot([0, bx], [0, by], color=COLOURS["pendulum"], lw=5, solid_capstyle="round", zorder=3)
    ax.add_patch(Circle((bx, by), 0.13, facecolor=COLOURS["pendulum"], edgecolor=COLOURS["axle"], lw=1.5,
                        zorder=4))
    if a:   # the level the yoke pitched from
        ax.plot([-R, R], [0, 0], color=COLOURS["hull_edge"], lw=1.5, ls=(0, (4, 3)), zorder=5)
    # the drive axle, seen end on, over everything
    ax.add_patch(Circle((0, 0), 0.07, facecolor=COLOURS["axle"], edgecolor=COLOURS["axle"], zorder=6))
    return _png(fig)


def draw_controller(size: int = SIZE_PX) -> bytes:
    """The heading controller's icon (the module's docstring), as PNG bytes."""
    from matplotlib.patches import Circle

    fig, ax = _canvas(size)
    R = HULL_FRACTION
    ax.add_patch(Circle((0, 0), R, facecolor=COLOURS["dial"], edgecolor=COLOURS["hull_edge"], lw=4, zorder=1))
    for k in range(12):      # the dial's ticks, every 30 deg
        (x0, y0), (x1, y1) = needle(30 * k, 0.85 * R), needle(30 * k, R)
        ax.plot([x0, x1], [y0, y1], color=COLOURS["hull_edge"], lw=2, zorder=2)
    for angle, colour, style in ((CONTROLLER_REFERENCE_DEG, "reference", (0, (3, 1.5))),
                                 (CONTROLLER_REFERENCE_DEG + CONTROLLER_ERROR_DEG, "heading", "-")):
        x, y = needle(angle, 0.8 * R)
        ax.plot([0, x], [0, y], color=COLOURS[colour], lw=7, ls=style, solid_capstyle="round", zorder=3)
    ax.add_patch(Circle((0, 0), 0.18, facecolor=COLOURS["hull"], edgecolor=COLOURS["hull_edge"], lw=2, zorder=4))
    return _png(fig)
