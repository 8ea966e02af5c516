"""Validation studies of ddbsc and the report behind ``ddbsc validate``.

Each study is a function returning a dataclass of plain numbers with ``to_markdown()`` and
``plot(outdir)``; :func:`validation.report.main` runs them all and writes ``report.md``, which
opens with the claims each section tests (:data:`validation.report.SECTIONS` declares them with
their bounds) and their verdicts. The tests call the studies with reduced parameters and assert
on the numbers. The derivations behind the studies are in ``docs/math.md``.

Studies
-------
- :func:`~validation.assembly_study.engine_vs_reference`: the finite-difference (paper's)
  M, D, K, force, U against :mod:`fem_reference` over refinements of the uniform and the
  knot-aligned grid, fitted orders, error at the FD default (``finite_difference_grid``).
- :func:`~validation.gauss_study.gauss_rules`: the Gauss rules of the default grid against
  the fine :mod:`fem_reference` assembly, beside the FD default; the same rule against
  :mod:`fem_reference` (implementation check); the measured rate in the number of points.
- :func:`~validation.assembly_study.misprinted_stencil`: eq. (21)'s printed mixed stencil.
- :func:`~validation.dynamics_study.rest_state_sign`: the sign of ``G^T M q0`` in eq. (23).
- :func:`~validation.dynamics_study.inertia_energy`: the inertia term, energy against dt.
- :func:`~validation.dynamics_study.energy_balance`: ``T + U + dissipated - work``.
- :func:`~validation.physics_study.mode_frequencies`, :func:`~validation.physics_study.string_sag`,
  :func:`~validation.physics_study.modal_damping`: textbook physics.
- :func:`~validation.experiments.table1`: Experiments 1 and 2 of the paper's Table 1.
"""

from .assembly_study import engine_vs_reference, misprinted_stencil
from .dynamics_study import energy_balance, inertia_energy, rest_state_sign
from .experiments import table1
from .gauss_study import gauss_rules
from .physics_study import modal_damping, mode_frequencies, string_sag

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
