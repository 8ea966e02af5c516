"""Geometry: B-spline bases, the disk B-spline curve and its region, and what a valid one is.

- :mod:`~ddbsc.geometry.bspline`: clamped knot vectors, basis functions and derivatives;
- :mod:`~ddbsc.geometry.curve`: :class:`DiskBSpline` (eq. 4) and its analytic Jacobian;
- :mod:`~ddbsc.geometry.region`: the outline with end caps, a region mesh;
- :mod:`~ddbsc.geometry.validity`: :class:`StateCheck`, the one test of a state.
"""

from .curve import DiskBSpline
from .region import outline, region_mesh
from .validity import StateCheck

__all__ = ["DiskBSpline", "StateCheck", "outline", "region_mesh"]
