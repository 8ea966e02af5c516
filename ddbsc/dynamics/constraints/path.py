"""Driven anchors: :class:`RigidPath`, a rigid motion over time that fixed disks follow."""

from __future__ import annotations

import numpy as np

from ...errors import ConstraintError


class RigidPath:
    """A rigid motion over time, to drive fixed disks along (a head that turns, a pole carried).

    At time t the disks held by a :class:`FixDisks` with this path are at their rest
    positions rotated by ``angle(t)`` about ``center`` and then moved by ``(x(t), y(t))``;
    radii are not moved. The motion is given by keyframes, or by a callable.

    Parameters
    ----------
    times : array_like, shape (k,), optional
        Strictly increasing keyframe times (s).
    x, y : array_like, shape (k,), optional
        Translation at each time (default 0).
    angle : array_like, shape (k,), optional
        Rotation at each time, in degrees, counter-clockwise (default 0).
    center : (float, float), optional
        Centre of the rotation (default: the centroid of the held disks).
    interpolation : {"smooth", "linear"}
        Between keyframes. ``"smooth"``: quintic pieces through the keys with monotone
        (PCHIP) slopes and no acceleration at the keys, so velocity and acceleration are
        continuous and the motion starts and stops at rest, easing in and out.
        ``"linear"``: straight lines; the velocity jumps at every keyframe, which is a blow
        to the strand. Before the first and after the last time the end values hold.
    motion : callable ``t -> (x, y, angle_degrees)``, optional
        Instead of keyframes; its velocity and acceleration are taken by central
        differences (steps 1e-5 s and 1e-4 s), so it should be smooth on that scale.

    Examples
    --------
    >>> turn = RigidPath([0.0, 1.0], angle=[0.0, 90.0], center=(0.0, 0.0))
    >>> turn.at(0.5)[2] == 45.0
    True
    """

    def __init__(self, times=None, x=None, y=None, angle=None, center=None,
                 interpolation: str = "smooth", motion=None):  # fmt: skip
        if interpolation not in ("smooth", "linear"):
            raise ConstraintError(
                f"interpolation must be 'smooth' or 'linear', got {interpolation!r}"
            )
        self.center = None if center is None else np.asarray(center, dtype=float)
        if self.center is not None and (
            self.center.shape != (2,) or not np.all(np.isfinite(self.center))
        ):
            raise ConstraintError(f"a path's center must be two finite numbers, got {center!r}")
        self._tracks = None
        if motion is not None:
            if not callable(motion):
                raise ConstraintError(f"a path's motion must be callable, got {motion!r}")
            self._motion = motion
            return
        t = np.atleast_1d(np.asarray(times if times is not None else [0.0], dtype=float))
        if t.ndim != 1 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise ConstraintError(f"a path's times must be finite and increasing, got {times!r}")
        tracks = []
        for name, values in (("x", x), ("y", y), ("angle", angle)):
            v = np.zeros(t.size) if values is None else np.atleast_1d(np.asarray(values, float))
            if v.shape != t.shape or not np.all(np.isfinite(v)):
                raise ConstraintError(
                    f"a path's {name} needs {t.size} finite values (one per time), got {values!r}"
                )
            tracks.append(v)
        self._times, self._tracks = t, np.array(tracks)  # (3, k)
        if t.size == 1:
            self._splines = None
        elif interpolation == "smooth":
            from scipy.interpolate import BPoly, PchipInterpolator

            slopes = np.zeros_like(self._tracks)
            if t.size >= 3:  # monotone slopes inside, at rest at both ends
                slopes[:, 1:-1] = PchipInterpolator(t, self._tracks, axis=1).derivative()(t[1:-1])
            # quintic pieces with no acceleration at the keys: the acceleration is continuous,
            # also where the motion starts (a jump there would strike every stiff mode)
            self._splines = [
                BPoly.from_derivatives(t, np.c_[track, slope, np.zeros_like(track)])
                for track, slope in zip(self._tracks, slopes, strict=True)
            ]
        else:
            from scipy.interpolate import make_interp_spline

            self._splines = [make_interp_spline(t, track, k=1) for track in self._tracks]

    def at(self, t: float, order: int = 0) -> tuple[float, float, float]:
        """``(x, y, angle_degrees)`` at time t, or its time derivative of ``order`` 1 or 2."""
        t = float(t)
        if self._tracks is None:
            f = self._motion
            if order == 0:
                values = f(t)
            elif order == 1:
                h = 1e-5
                values = (np.asarray(f(t + h), float) - np.asarray(f(t - h), float)) / (2 * h)
            else:
                h = 1e-4
                values = (
                    np.asarray(f(t + h), float) - 2 * np.asarray(f(t), float)
                    + np.asarray(f(t - h), float)
                ) / h**2  # fmt: skip
        elif self._splines is None or not self._times[0] < t < self._times[-1]:
            end = self._tracks[:, 0 if self._splines is None or t <= self._times[0] else -1]
            values = end if order == 0 else np.zeros(3)
        else:
            values = [spline(t, nu=order) for spline in self._splines]
        x, y, angle = values
        return float(x), float(y), float(angle)

    def positions(self, rest: np.ndarray, t: float, order: int = 0) -> np.ndarray:
        """Where the rest positions ``rest`` (k, 2) are at time t, shape (k, 2); with
        ``order`` 1 or 2 their velocities or accelerations."""
        center = rest.mean(axis=0) if self.center is None else self.center
        rel = rest - center
        x, y, angle = self.at(t)
        theta = np.radians(angle)
        c, s = np.cos(theta), np.sin(theta)
        turned = np.c_[c * rel[:, 0] - s * rel[:, 1], s * rel[:, 0] + c * rel[:, 1]]
        if order == 0:
            return center + turned + [x, y]
        dx, dy, dangle = self.at(t, 1)
        w = np.radians(dangle)
        quarter = np.c_[-turned[:, 1], turned[:, 0]]  # d(turned)/d(theta)
        if order == 1:
            return w * quarter + [dx, dy]
        ddx, ddy, ddangle = self.at(t, 2)
        return np.radians(ddangle) * quarter - w**2 * turned + [ddx, ddy]

    def __repr__(self) -> str:
        return "RigidPath(...)"
