"""Validation studies of ddbsc and the report behind ``ddbsc validate``.

Each study is a function returning a dataclass of plain numbers with ``to_markdown()`` and
``plot(outdir)``; :func:`validation.report.main` runs them all and writes ``report.md``, which
opens with the claims each section tests (:data:`validation.report.SECTIONS` declares them with
their bounds) and their verdicts. The tests call the studies with reduced parameters and assert
on the numbers. The derivations behind the studies are in ``docs/math.md``.

Studies
-------
- :func:`~validation.studies.assembly.engine_vs_reference`: the finite-difference (paper's)
  M, D, K, force, U against :mod:`fem_reference` over refinements of the uniform and the
  knot-aligned grid, fitted orders, error at the FD default (``finite_difference_grid``).
- :func:`~validation.studies.gauss.gauss_rules`: the Gauss rules of the default grid against
  the fine :mod:`fem_reference` assembly, beside the FD default; the same rule against
  :mod:`fem_reference` (implementation check); the measured rate in the number of points.
- :func:`~validation.studies.stencil.misprinted_stencil`: eq. (21)'s printed mixed stencil.
- :func:`~validation.studies.rest.rest_state_sign`: the sign of ``G^T M q0`` in eq. (23).
- :func:`~validation.studies.inertia.inertia_energy`: the inertia term, energy against dt.
- :func:`~validation.studies.balance.energy_balance`: ``T + U + dissipated - work``.
- :func:`~validation.studies.modes.mode_frequencies`, :func:`~validation.studies.sag.string_sag`,
  :func:`~validation.studies.damping.modal_damping`: textbook physics.
- :func:`~validation.studies.table1.table1`: Experiments 1 and 2 of the paper's Table 1.
"""

from .studies.assembly import engine_vs_reference
from .studies.balance import energy_balance
from .studies.damping import modal_damping
from .studies.gauss import gauss_rules
from .studies.inertia import inertia_energy
from .studies.modes import mode_frequencies
from .studies.rest import rest_state_sign
from .studies.sag import string_sag
from .studies.stencil import misprinted_stencil
from .studies.table1 import table1

__all__ = [
    "energy_balance",
    "engine_vs_reference",
    "gauss_rules",
    "inertia_energy",
    "main",
    "misprinted_stencil",
    "modal_damping",
    "mode_frequencies",
    "rest_state_sign",
    "string_sag",
    "table1",
]


def main(outdir="results/validation", quick: bool = False):
    """Write the validation report; see :func:`validation.report.main`."""
    from .report import main as _main

    return _main(outdir, quick)
