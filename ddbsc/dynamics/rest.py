"""Which rest shape a simulation measures its elastic energy from (``rest=`` arguments)."""

from __future__ import annotations

from ..errors import ParameterError
from ..geometry.curve import DiskBSpline


def rest_curves(rest, curves: tuple[DiskBSpline, ...]) -> tuple[DiskBSpline, ...] | None:
    """One rest curve per strand from a ``rest`` argument, or None for the paper's energy.

    Parameters
    ----------
    rest : None, "initial", DiskBSpline or sequence of DiskBSpline
        None: no rest shape; "initial": the curves themselves; a curve: the same rest
        shape for every strand; a sequence: one per strand.
    curves : tuple of DiskBSpline
        The simulated curves (one per strand).
    """
    if rest is None:
        return None
    if isinstance(rest, str):
        if rest != "initial":
            raise ParameterError(f"rest must be None, 'initial' or curves, got {rest!r}")
        return tuple(curves)
    if isinstance(rest, DiskBSpline):
        return (rest,) * len(curves)
    try:
        out = tuple(rest)
    except TypeError:
        raise ParameterError(
            f"rest must be None, 'initial', a DiskBSpline or one per strand, got {rest!r}"
        ) from None
    if len(out) != len(curves) or not all(isinstance(c, DiskBSpline) for c in out):
        raise ParameterError(
            f"rest needs one DiskBSpline per strand ({len(curves)}), got {len(out)} items"
        )
    return out
