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

and commit the result; ``tests/scenes/test_rest_scenes.py`` checks that the files are what
this script writes.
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
    mass, stretching, bending, damping = (
        np.asarray(f(u) if callable(f) else f, dtype=float)
        for f in (mass, stretching, bending, damping)
    )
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
    L = length(disks)
    q = rho_a * G
    wind = 12.0 * q  # per unit length
    value = wind * length(disks) / 2  # per unit parameter area (a0 about L, v over [-1, 1])
    omega1 = 1.8751**2 * np.sqrt(ei / (rho_a * L**4))  # a straight cantilever's
    zeta, f1 = 100 * damping / (2 * rho_a * omega1), omega1 / (2 * np.pi)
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
# {damping:g} kg/(mm s) (about {zeta:.0f} % of critical in the first mode, {f1:.1f} Hz).
# The wind is {wind / q:.0f} times the weight per unit length at its peak. Radii are held.

[scene]
name = "curled-tail"
description = "rest shape: a cat's curled tail, flicked by a gust, springs back to its curl"

{material_text(tables)}

[simulation]
rest = "initial"
scheme = "implicit"
# the densities are tabulated along u and interpolated linearly: their kinks inside the
# knot spans hold Gauss quadrature of K near 1e-6 (the default tolerance) even at 32
# points a span; 1e-3 is far below what the animation shows
grid_tolerance = 1e-3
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


def drooping_palm() -> str:
    # A frond: rises at 50 degrees and arches down by 70 degrees along its length; wide in the
    # middle, pointed at the tip. Its stem (the rachis) is stiffer and heavier near the crown.
    L, rho_a, ei, damping = 450.0, 6.0e-4, 5.9e7, 8.0e-4
    r_stem = 8.0
    ea = 4 * ei / r_stem**2
    frond = stroke(
        (0.0, 0.0),
        L,
        lambda s: np.radians(62.0 - 62.0 * s),
        lambda s: 3.0 + 24.0 * np.sin(np.pi * s**0.75) ** 1.5 + 1.5 * (1 - s),
        10,
    )
    taper = lambda u: 1.3 - 0.6 * u  # noqa: E731  (mean 1 over the frond)
    stiff = lambda u: (1.6 - 1.2 * u) ** 2 / 1.12  # noqa: E731  (mean 1; 16 x at the crown)
    tables = rod_tables(
        frond,
        mass=lambda u: rho_a * taper(u),
        stretching=lambda u: ea * stiff(u),
        bending=lambda u: ei * stiff(u),
        damping=lambda u: damping * taper(u),
    )
    ell = length(frond)
    trunk = stroke(
        (0.0, 0.0),
        482.0,
        lambda s: np.radians(87.0 - 8.0 * s),
        lambda s: 24.0 - 10.0 * s,
        7,
    )
    crown = np.round(DiskBSpline(trunk).skeleton(1.0), 1)
    fronds = []
    for k, turn in enumerate((-30.0, -8.0, 16.0)):
        right = transformed(frond, turn)
        left = transformed(frond, turn, mirror=True)
        fronds.append((f"frond-right-{k + 1}", right + [*crown, 0]))
        fronds.append((f"frond-left-{k + 1}", left + [*crown, 0]))
    trunk_tables = rod_tables(trunk, mass=0.02, stretching=1e9, bending=1e11, damping=0.0)
    q = rho_a * G
    wind = 1.1 * q
    value = wind * ell / 2
    omega1 = 1.8751**2 * np.sqrt(ei / (rho_a * ell**4))
    held = ", ".join(str(i) for i in range(2, len(trunk)))
    grams, m_root, m_tip = 1000 * rho_a * ell, rho_a * taper(0.0), rho_a * taper(1.0)
    ei_root, ei_tip, droop = ei * stiff(0.0), ei * stiff(1.0), q * ell**3 / ei
    f1 = omega1 / (2 * np.pi)
    return f"""\
# Palm leaves that keep their arch (a rest-shape scene): six fronds, drawn arching out of the
# crown of a trunk, keep that shape as their rest shape ([simulation] rest = "initial"); the
# paper's palm-leaves scene has no rest shape and its leaves change length under the loads.
# Their weight comes on over 0.6 s and they droop; from 1.2 s a wind from the left rises,
# blows in waves of 0.9 Hz and dies away at 3.3 s; then they settle back to their drooped
# shape by 5 s. Each frond's stem is clamped at the crown (first two disks).
#
# The fronds are rods (ddbsc.Material.rod, tabulated along u by tools/generate_rest_scenes.py,
# which writes this file): lengths in mm, mass in kg, time in s. A frond is {ell:.0f} mm long and
# weighs {grams:.0f} g, heavier near the crown ({m_root:.2g} kg/mm) than at the tip ({m_tip:.2g});
# its bending stiffness EI falls from {ei_root:.3g} to {ei_tip:.3g} kg mm^3/s^2 along it (mean
# weight q L^3 / EI = {droop:.1f}: it droops visibly), EA = 4 EI / r^2 with r = {r_stem:.0f} mm;
# first bending mode about {f1:.1f} Hz. All fronds share one shape (rotated or mirrored), so
# they share the material and are stepped as one batch. The wind peaks at {wind / q:.1f} x their
# weight.
# The trunk is scenery: its centres are held. No radius is held: the radii keep their size by
# their own stiffness (the radial term of Material.rod).

[scene]
name = "drooping-palm"
description = "rest shape: palm fronds droop under their weight, wave in the wind and recover"

{material_text(tables)}

[simulation]
rest = "initial"
scheme = "implicit"
# the densities are tabulated along u and interpolated linearly: their kinks inside the
# knot spans hold Gauss quadrature of K near 1e-6 (the default tolerance) even at 32
# points a span; 1e-3 is far below what the animation shows
grid_tolerance = 1e-3
dt = 0.02
duration = 5.0

[output]
every = 2
grid = [81, 9]

[[constraints]]
type = "fix_disks"
disks = [0, 1]
coords = "xyr"

[[forces]]
type = "gravity"
g = [0, {-G:g}]
profile = {{ type = "keyframes", times = [0, 0.6], values = [0, 1], interpolation = "smooth" }}

[[forces]]
type = "distributed"
value = [{number(value)}, 0]
profile = {{ type = "product", of = [
    {{ type = "gust", start = 1.2, rise = 0.5, hold = 1.0, fall = 0.6 }},
    {{ type = "sinusoid", frequency = 0.9, amplitude = 0.5, offset = 1, phase = -1.5708 }},
] }}

[[curves]]
name = "trunk"
disks = {disks_text(trunk)}

[[curves.constraints]]
type = "fix_disks"
disks = [{held}]
coords = "xy"

{material_text(trunk_tables, header="[curves.material]")}

{curves_text(fronds)}
"""


def lock(phi_deg, end_deg, lift, top=(0.0, 40.0), scalp=95.0, drop=110.0, n_disks=10):
    """A lock of hair rooted on the scalp (the circle ``scalp`` about ``top``) at angle
    ``phi_deg``, combed around the head (clockwise if ``end_deg < phi_deg``) to ``end_deg``,
    lifting off the scalp by ``lift`` as it goes, then falling ``drop`` straight down."""
    t = np.linspace(0.0, 1.0, 200)
    psi = np.radians(phi_deg + (end_deg - phi_deg) * t)
    rho = scalp + 3.0 + lift * t**0.6
    arc = np.column_stack([top[0] + rho * np.cos(psi), top[1] + rho * np.sin(psi)])
    line = arc[-1] + np.column_stack([np.zeros(60), -np.linspace(0.0, drop, 60)])
    pts = np.vstack([arc, line[1:]])
    seg = np.hypot(*np.diff(pts, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)]) / seg.sum()
    radius = 7.0 - 3.5 * s
    return np.round(greville_disks(np.column_stack([pts, radius]), n_disks), 1)


def turning_head() -> str:
    rho_a, damping = 1.3e-5, 2.0e-5
    neck = (0.0, -110.0)
    head = np.array([[0, -40, 80], [0, -13, 95], [0, 13, 100], [0, 40, 95]], dtype=float)
    head_tables = rod_tables(head, mass=0.01, stretching=1e9, bending=1e11, damping=0.0)
    locks = []
    for k, phi in enumerate((84.0, 66.0, 48.0, 30.0)):
        right = lock(phi, -25.0, lift=42.0 - 8.0 * k)
        left = transformed(right, mirror=True)
        ell = length(right)
        ei = rho_a * G * ell**3 / 3.0  # a styled lock: its weight bends it, a little
        ea = 4 * ei / 5.0**2
        t = rod_tables(right, mass=rho_a, stretching=ea, bending=ei, damping=damping)
        locks.append((k, right, left, t, ell, ei))
    angle = "[0, 0, 30, -30, 0, 0]"
    times = "[0, 0.5, 1.1, 2.0, 2.6, 3.6]"
    path = (
        f"{{ times = {times}, angle = {angle}, center = [{number(neck[0])}, {number(neck[1])}] }}"
    )
    curve_parts = []
    for k, right, left, t, _, _ in locks:
        for side, disks in (("right", right), ("left", left)):
            curve_parts.append(
                f'[[curves]]\nname = "lock-{side}-{k + 1}"\ndisks = {disks_text(disks)}\n\n'
                + material_text(t, header="[curves.material]")
            )
    curves = "\n\n".join(curve_parts)
    ells = [ell for *_, ell, _ in locks]
    eis = [ei for *_, ei in locks]
    held = ", ".join(str(i) for i in range(2, len(head)))
    neck_text = f"({number(neck[0])}, {number(neck[1])})"
    return f"""\
# Hair on a head that turns (a rest-shape scene): eight locks, combed around the head and
# falling to the shoulders, keep their style as their rest shape ([simulation] rest =
# "initial"). Their roots (first two disks) are driven with the head: a fixed-disk constraint
# with a path that rotates about the neck at {neck_text} by smooth keyframes
# (angle = {angle} degrees at times = {times} s).
# The head tilts one way, then the other, then back; the hair follows, swings and settles
# back into its style. The head is scenery: its centres follow the same path. No radius is
# held: every radius keeps its size by its own stiffness (the radial term of Material.rod).
#
# The locks are rods (ddbsc.Material.rod, tabulated along u by tools/generate_rest_scenes.py,
# which writes this file): lengths in mm, mass in kg, time in s. A lock is {min(ells):.0f} to
# {max(ells):.0f} mm long and weighs {rho_a:g} kg/mm (some 2000 hairs). Styled, it is stiffer
# than its hairs apart: EI = q L^3 / 3 ({min(eis):.3g} to {max(eis):.3g} kg mm^3/s^2; held out
# straight, its weight would bend its tip down by 3/8 of its length). EA = 4 EI / r^2 with
# r = 5 mm. Each lock has its own shape, so its own material (the two of a mirrored pair share
# one and are stepped together); the scene's [material] is only a default.

[scene]
name = "turning-head"
description = "rest shape: styled locks of hair follow a head that turns, and keep their style"

[material]
mu = 1

[simulation]
rest = "initial"
scheme = "implicit"
# the densities are tabulated along u and interpolated linearly: their kinks inside the
# knot spans hold Gauss quadrature of K near 1e-6 (the default tolerance) even at 32
# points a span; 1e-3 is far below what the animation shows
grid_tolerance = 1e-3
dt = 0.0125
duration = 3.6

[output]
every = 2
grid = [61, 7]

[[constraints]]
type = "fix_disks"
disks = [0, 1]
coords = "xyr"
path = {path}

[[forces]]
type = "gravity"
g = [0, {-G:g}]
profile = {{ type = "keyframes", times = [0, 0.4], values = [0, 1], interpolation = "smooth" }}

[[curves]]
name = "head"
disks = {disks_text(head)}

[[curves.constraints]]
type = "fix_disks"
disks = [{held}]
coords = "xy"
path = {path}

{material_text(head_tables, header="[curves.material]")}

{curves}
"""


def main() -> None:
    for name, make in (
        ("curled-tail", curled_tail),
        ("drooping-palm", drooping_palm),
        ("turning-head", turning_head),
    ):
        path = SCENES / f"{name}.toml"
        path.write_text(make())
        print(f"wrote {path.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
