"""Write the built-in rest-shape scenes: ``curled-tail``, ``drooping-palm`` and ``turning-head``.

Each scene is a set of drawn strokes that keep the shape they were drawn in
(``[simulation] rest = "initial"``), with the densities of a real rod: a mass, a stretching
stiffness EA and a bending stiffness EI per unit length, turned into the paper's densities per
unit parameter area by the formulas of :meth:`ddbsc.Material.rod`:

    mu = rho_A a0 / 2,  gamma = c a0 / 2,  alpha11 = EA / (2 a0),
    alpha22 = EA a0 / (2 r0^2),  beta11 = EI / (2 a0^3),  beta12 = beta22 = 0,

with ``a0(u) = |c0'(u)|`` the drawn curve's parameter speed and ``r0(u)`` its radius. A scene
file gives densities as values along u (linearly interpolated), so they are tabulated here at
evenly spaced u. Every stroke is a centreline given by its turning angle along the arc length,
sampled densely and turned into control disks at the Greville abscissae of the clamped uniform
knots (:func:`ddbsc.geometry.fit.greville_disks`): then the parameter speed is nearly constant
and a straight stroke has exactly constant speed. The strokes of one scene that share a shape
(rotated or mirrored) share the material, so that the runner steps them as one batch.

Units: millimetres, kilograms and seconds (a force is kg mm / s^2, g = 9810 mm/s^2).

Run from the repository root (a second or two)::

    .venv/bin/python tools/generate_rest_scenes.py

and commit the result; ``tests/test_rest_scenes.py`` checks that the files are what this script
writes.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from ddbsc.geometry.curve import DiskBSpline  # noqa: E402
from ddbsc.geometry.fit import greville_disks  # noqa: E402

SCENES = ROOT / "ddbsc" / "scenes"
G = 9810.0  # mm/s^2
#: Values per density table (at evenly spaced u).
SAMPLES = 17


# -- strokes --------------------------------------------------------------------------------
def stroke(start, length, turning, radius, n_disks, samples=400):
    """Control disks of a stroke from ``start`` whose tangent angle is ``turning(s)`` (radians,
    s in [0, 1] the fraction of the arc length) and radius ``radius(s)``."""
    s = np.linspace(0.0, 1.0, samples)
    theta = turning(s)
    ds = length / (samples - 1)
    mid = 0.5 * (theta[1:] + theta[:-1])
    x = start[0] + np.concatenate([[0.0], np.cumsum(np.cos(mid) * ds)])
    y = start[1] + np.concatenate([[0.0], np.cumsum(np.sin(mid) * ds)])
    disks = greville_disks(np.column_stack([x, y, radius(s)]), n_disks)
    return np.round(disks, 1)


def transformed(disks, angle_deg=0.0, mirror=False, about=(0.0, 0.0)):
    """The disks mirrored (x -> -x about ``about``) and rotated by ``angle_deg`` about it."""
    out = disks.copy()
    c = np.asarray(about, dtype=float)
    xy = out[:, :2] - c
    if mirror:
        xy[:, 0] = -xy[:, 0]
    a = np.radians(angle_deg)
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    out[:, :2] = np.round(xy @ rot.T + c, 1)
    return out


def rod_tables(disks, *, mass, stretching, bending, damping):
    """The paper's densities of the rod with these properties per unit length, drawn as
    ``disks`` (the formulas of :meth:`ddbsc.Material.rod`), tabulated along u."""
    curve = DiskBSpline(disks)
    u = np.linspace(0.0, 1.0, SAMPLES)
    dc = curve.skeleton(u, 1)
    a0 = np.hypot(dc[:, 0], dc[:, 1])
    r0 = curve.radius(u)
    return {
        "mu": mass * a0 / 2,
        "gamma": damping * a0 / 2,
        "alpha11": stretching / (2 * a0),
        "alpha22": stretching * a0 / (2 * r0**2),
        "beta11": bending / (2 * a0**3),
    }


def length(disks) -> float:
    curve = DiskBSpline(disks)
    u = np.linspace(0.0, 1.0, 2001)
    c = curve.skeleton(u)
    return float(np.sum(np.hypot(*np.diff(c, axis=0).T)))


# -- TOML -----------------------------------------------------------------------------------
def number(v: float) -> str:
    v = float(v)
    if v == 0:
        return "0"
    if 1e-3 <= abs(v) < 1e6:
        text = f"{v:.6g}"
    else:
        text = f"{v:.5e}"
        mant, exp = text.split("e")
        text = f"{float(mant):.5g}e{int(exp)}"
    return text


def row_list(values, per_line=6, indent=4) -> str:
    items = [number(v) for v in values]
    lines = [", ".join(items[i : i + per_line]) for i in range(0, len(items), per_line)]
    pad = " " * indent
    return "[\n" + ",\n".join(pad + line for line in lines) + ",\n]"


def disks_text(disks, indent=9) -> str:
    rows = [f"[{number(x)}, {number(y)}, {number(r)}]" for x, y, r in disks]
    lines, line = [], ""
    for row in rows:
        piece = row if not line else line + ", " + row
        if len(piece) + indent > 92 and line:
            lines.append(line + ",")
            line = row
        else:
            line = piece
    lines.append(line)
    return "[" + ("\n" + " " * indent).join(lines) + "]"


def material_text(tables, header="[material]") -> str:
    out = [header]
    out.append(f"mu = {{ along_u = {row_list(tables['mu'])} }}")
    if np.any(tables["gamma"] > 0):
        out.append(f"gamma = {{ along_u = {row_list(tables['gamma'])} }}")
    out.append(
        f"alpha = [{{ along_u = {row_list(tables['alpha11'])} }},\n"
        f"         {{ along_u = {row_list(tables['alpha22'])} }}]"
    )
    out.append(f"beta = [{{ along_u = {row_list(tables['beta11'])} }}, 0, 0]")
    return "\n".join(out)


def curves_text(curves, extra="") -> str:
    out = []
    for name, disks in curves:
        out.append(f'[[curves]]\nname = "{name}"\ndisks = {disks_text(disks)}' + extra)
    return "\n\n".join(out)


# -- the scenes -----------------------------------------------------------------------------
def curled_tail() -> str:
    L, rho_a, ei = 340.0, 3.0e-4, 1.2e8
    r_mid = 10.0
    ea = 4 * ei / r_mid**2  # a solid round rod of radius r_mid: EI / EA = r^2 / 4
    damping = 8e-4
    disks = stroke(
        (0.0, 0.0),
        L,
        lambda s: np.radians(80.0 + 310.0 * s**2.6),
        lambda s: 14.0 - 8.0 * s,
        14,
    )
    tables = rod_tables(disks, mass=rho_a, stretching=ea, bending=ei, damping=damping)
    q = rho_a * G
    wind = 12.0 * q  # per unit length
    value = wind * length(disks) / 2  # per unit parameter area (a0 about L, v over [-1, 1])
    return f"""\
# A cat's curled tail (a rest-shape scene): the tail is drawn curled, and it keeps that curl:
# the elastic energy is measured from the drawn shape ([simulation] rest = "initial"), not from
# zero as in the paper. Its root (first two disks) is clamped to the cat; its weight comes on
# smoothly over 0.4 s and sags the curl a little; a gust of wind from the left flicks it at
# 0.5 s, and when the gust has passed it springs back to its curl.
#
# The densities are those of a rod (ddbsc.Material.rod, tabulated along u by
# tools/generate_rest_scenes.py, which writes this file): lengths in mm, mass in kg, time in
# s. Length {L:.0f} mm, mass {rho_a * L * 1000:.0f} g ({rho_a:g} kg/mm), bending stiffness
# EI = {ei:.3g} kg mm^3/s^2 (gravity q L^3 / EI = {q * L**3 / ei:.2f}), stretching
# EA = 4 EI / r^2 = {ea:.3g} kg mm/s^2 (a solid round rod of radius {r_mid:.0f} mm), damping
# {damping:g} kg/(mm s) (about {100 * damping / (2 * rho_a * 3.516 * np.sqrt(ei / (rho_a * L**4))):.0f} % of critical in the first mode).
# The wind is {wind / q:.0f} times the weight per unit length at its peak. Radii are held.

[scene]
name = "curled-tail"
description = "rest shape: a cat's curled tail, flicked by a gust, springs back to its curl"

{material_text(tables)}

[simulation]
rest = "initial"
scheme = "implicit"
dt = 0.01
duration = 2.5

[output]
every = 2
grid = [81, 9]

[[constraints]]
type = "fix_disks"
disks = [0, 1]
coords = "xyr"

[[constraints]]
type = "constant_radii"

[[forces]]
type = "gravity"
g = [0, {-G:g}]
profile = {{ type = "keyframes", times = [0, 0.4], values = [0, 1], interpolation = "smooth" }}

[[forces]]
type = "distributed"
value = [{number(value)}, 0]
profile = {{ type = "gust", start = 0.5, rise = 0.1, hold = 0.1, fall = 0.2 }}

{curves_text([("tail", disks)])}
"""


def main() -> None:
    for name, make in (("curled-tail", curled_tail),):
        path = SCENES / f"{name}.toml"
        path.write_text(make())
        print(f"wrote {path.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
