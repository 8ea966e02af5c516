"""Everything about an assembly that does not depend on the control disks, built once."""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError
from ..geometry.bspline import basis_derivatives
from ..geometry.curve import DiskBSpline
from ..limits import DENSE_MAX
from ..material import DENSITIES, Material
from .backends import Backend, make_backend
from .grids import GaussGrid, as_grid
from .scatter import Scatter
from .terms import STIFFNESS

KERNELS = ("auto", "numba", "numpy")


class AssemblyPlan:
    """The basis tables, weighted densities, backend and sparsity pattern of an assembly.

    Built once per (knot vector, degree, grid, material) and reused at every time step.
    A plan may serve a batch of ``strands`` curves that share the basis and the material:
    their coordinates are stacked as ``p = [p_0, p_1, ...]`` (shape (S 3N,)) and their
    matrices form one block-diagonal system, assembled by the same kernels.

    Parameters
    ----------
    curve : DiskBSpline
        Supplies the knot vector and degree, and the shape that :func:`default_grid` (and
        the envelope check's points) are chosen for.
    material : Material
    grid : (int, int) or Grid, optional
        Default the heuristic rule (:func:`~ddbsc.assembly.grids.heuristic_grid`, unchecked:
        pass :func:`~ddbsc.assembly.default_grid` for the rule checked to its tolerance on
        K, as ``Simulation``, ``static_solve``, ``modes`` and ``assemble`` do); a pair is
        the paper's uniform finite-difference grid.
    strands : int, default 1
        Number of curves assembled together.
    kernel : {"auto", "numba", "numpy"}, default "auto"
        Backend of a Gauss grid: the compiled kernels ("auto" takes them when numba is
        installed) or the numpy reference. Finite-difference grids have one backend.
    rest : sequence of DiskBSpline, optional
        One rest curve per strand: the elastic energy is then measured from them
        (:mod:`ddbsc.assembly.rest`) instead of the paper's stiffness terms.

    Attributes
    ----------
    grid : Grid
    backend : Backend
        Chosen once, from the grid and ``kernel``.
    kernel : str
        The backend's name: "numba", "numpy" or "differences".
    first : ndarray of int, shape (nu,)
        First active disk at each u-point.
    ders : ndarray, shape (nu, d + 1, degree + 1)
        Basis derivatives of the active disks at the u-points (d = 3 on a Gauss grid, 1
        on a finite-difference grid).
    densities : dict of str -> ndarray, shape (nu, nv)
        Material densities times the quadrature weights.
    terms : tuple of Term
        The stiffness terms whose density is not zero.
    scatter : Scatter
    dense : bool
        True if the matrices are also kept as dense per-strand blocks (the fast path: a
        Gauss grid and at most :data:`DENSE_MAX` coordinates a strand).
    """

    #: Upper bound on the floats of one strand chunk's temporaries (about 64 MB).
    CHUNK_FLOATS = 8_000_000

    def __init__(
        self,
        curve: DiskBSpline,
        material: Material,
        grid=None,
        strands: int = 1,
        kernel: str = "auto",
        rest=None,
    ):
        if kernel not in KERNELS:
            raise ParameterError(f"kernel must be 'auto', 'numba' or 'numpy', got {kernel!r}")
        from .backends.numba_gauss import AVAILABLE

        if kernel == "numba" and not AVAILABLE:
            raise ParameterError("kernel='numba' needs numba: pip install numba")
        self.grid = grid = as_grid(curve, grid)  # None: the heuristic rule
        self.degree = k = curve.degree
        self.knots = curve.knots
        self.n_disks = n = curve.n_disks
        self.strands = int(strands)
        self.material = material
        nu, nv = grid.shape
        gauss = isinstance(grid, GaussGrid)
        # derivatives 0..3 for the Gauss jets; 0..2 on a finite-difference grid (J needs
        # 0..1, the rest-shape terms c'')
        span, ders = basis_derivatives(curve.knots, k, grid.u, 3 if gauss else 2, grid.spans)
        self.first = span - k
        self.ders = ders
        uu, vv = np.meshgrid(grid.u, grid.v, indexing="ij")
        self.densities = {
            name: np.broadcast_to(material.density(name, uu, vv), (nu, nv)) * grid.weights
            for name in DENSITIES
        }
        self.roots = {name: np.sqrt(w)[:, :, None, None] for name, w in self.densities.items()}
        # With a rest shape the paper's stiffness terms give way to the rest-shape terms.
        paper = rest is None
        self.terms = tuple(t for t in STIFFNESS if paper and not material.is_zero(t.density))
        # Damping proportional to mass: D = (gamma / mu) M, one product less.
        self.damping_ratio = _damping_ratio(material, self.densities)
        self.dense = bool(gauss and 3 * n <= DENSE_MAX)
        self.chunk = 1  # set below, from the backend's cell width
        self.backend: Backend = make_backend(self, kernel)
        self.kernel = self.backend.name
        if gauss:  # one cell per knot span: every point of a span has the same disks
            lo, width = self.first[:: grid.per_span], k + 1
        else:
            lo, width = self.backend.lo, self.backend.width
        per_strand = nu * nv * 2 * 3 * width * (40 if gauss else 4)
        self.chunk = max(1, min(self.strands, self.CHUNK_FLOATS // per_strand))
        self.scatter = Scatter(n, lo, width, self.strands, self.backend.order)
        #: The rest shape (:class:`~ddbsc.assembly.rest.RestShape`), or None: the paper's energy.
        self.rest = None
        if rest is not None:
            from .rest import RestShape

            self.rest = RestShape(self, rest)

    @property
    def size(self) -> int:
        """Number of coordinates of the whole batch, ``S 3N``."""
        return 3 * self.n_disks * self.strands

    def chunks(self) -> list[slice]:
        """Slices of strands processed together, bounding the numpy kernels' temporaries."""
        return [
            slice(i, min(i + self.chunk, self.strands)) for i in range(0, self.strands, self.chunk)
        ]

    # -- per-instant quantities: leading axis = strands --------------------------------------
    def fields(self, p: np.ndarray):
        """``c, c', r, r'`` at the u-points, shapes (S, nu, 2), (S, nu, 2), (S, nu), (S, nu)."""
        d = self.backend.derivatives(p, 1)
        return d[..., 0, :2], d[..., 1, :2], d[..., 0, 2], d[..., 1, 2]

    def region_points(self, p: np.ndarray) -> np.ndarray:
        """``s(u, v)`` at every point, shape (S, nu, nv, 2)."""
        from ..geometry.curve import region_point

        c, dc, r, dr = self.fields(p)
        v = self.grid.v
        return region_point(c[:, :, None, :], dc[:, :, None, :], r[..., None], dr[..., None], v)

    def coefficients(self, p: np.ndarray) -> np.ndarray:
        """Jacobian coefficients ``A0, A1`` at every point, shape (2, S, nu, nv, 2, 3)."""
        from ..geometry.curve import jacobian_coefficients

        _, dc, r, dr = self.fields(p)
        v = self.grid.v
        return np.stack(jacobian_coefficients(dc[:, :, None, :], r[..., None], dr[..., None], v))

    def exact_coefficients(self, p: np.ndarray):
        """``A0, A1`` and their exact (u, v) derivatives at the Gauss points.

        Returns
        -------
        A0, A1 : ndarray, shape (6, S, nu, nv, 2, 3)
            Derivative of order (a, b) at index ``integrands.INDEX[a, b]``.
        """
        from .backends.numpy_gauss import NumpyGauss

        if not isinstance(self.grid, GaussGrid):
            raise ParameterError("exact coefficients exist on a Gauss grid only")
        return NumpyGauss(self).jets(p)

    def inertial_force(self, p, acc, pdot, coefficients=None) -> np.ndarray:
        """``M acc + D p' + I(p, p') p'`` at p without assembling M or D: the same sums as
        the matrices' products in another order (equal to round-off), a fraction of the
        cost.

        Parameters
        ----------
        p, acc, pdot : ndarray, shape (S 3N,)
            Coordinates, an acceleration and a velocity.
        coefficients : ndarray, shape (2, S, nu, nv, 2, 3), optional
            The point coefficients at p (computed when not given).
        """
        backend = self.backend
        p, acc, pdot = (np.asarray(x, dtype=float) for x in (p, acc, pdot))
        if coefficients is None:
            coefficients = backend.coefficients(p)
        ratio = self.damping_ratio
        if ratio is not None:  # D = ratio M: one product
            return backend.inertia(p, pdot, coefficients, acc + ratio * pdot)
        out = backend.inertia(p, pdot, coefficients, acc)
        values = backend.point_values(pdot, coefficients)
        return out + self.integrate_jt(coefficients, values, self.densities["gamma"])

    def integrate_jt(self, coefficients, values: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """``sum w J^T f`` over the points: a generalized vector of shape (S 3N,).

        Parameters
        ----------
        coefficients : ndarray, shape (2, S, nu, nv, 2, 3)
        values : ndarray, shape (S, nu, nv, 2), (nu, nv, 2) or (2,)
        weights : ndarray, shape (nu, nv)
        """
        return self.backend.integrate(np.asarray(coefficients), values, weights)


def _damping_ratio(material, densities: dict) -> float | None:
    """``gamma / mu`` where the damping density is that multiple of the mass density, else
    None; 0.0 without damping.

    Scalars, or densities that vary (a rod's, per unit length of a rest curve whose speed
    varies) in a ratio constant on the grid to 1e-14: then D and ``(gamma / mu) M`` differ
    by round-off only.
    """
    if material.is_zero("gamma"):
        return 0.0
    mu, gamma = material.mu, material.gamma
    if isinstance(mu, float) and isinstance(gamma, float):
        return gamma / mu if mu > 0 else None
    mu_w, gamma_w = densities["mu"], densities["gamma"]
    if not np.all(mu_w > 0):
        return None
    ratio = gamma_w / mu_w
    first = float(ratio.flat[0])
    return first if np.all(np.abs(ratio - first) <= 1e-14 * abs(first)) else None
