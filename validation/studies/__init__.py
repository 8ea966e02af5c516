"""The studies of the validation report, one module per section of
:data:`validation.report.SECTIONS`, named by the section's key.

Each module holds one study: a function returning a dataclass of plain numbers with
``to_markdown()`` and ``plot(outdir)``, and the pieces only that study uses. What several
studies share is in :mod:`validation.common`; the independent references they measure
against (solve_ivp, solve_bvp, closed forms, fem_reference) are in :mod:`validation.references`.
"""
