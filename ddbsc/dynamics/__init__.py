"""Dynamics: forces, constraints, time stepping, simulations, equilibria and modes.

- :mod:`~ddbsc.dynamics.forces`: distributed, gravity, point, disk and follower loads;
- :mod:`~ddbsc.dynamics.constraints`: linear constraints reduced to ``p = G q + q0``;
- :mod:`~ddbsc.dynamics.integrators`: the schemes of section 6.2 as ``A p+ = b``;
- :mod:`~ddbsc.dynamics.schemes`: one module per scheme behind the ``Scheme`` protocol;
- :mod:`~ddbsc.dynamics.simulation`: :class:`Simulation` and :class:`State`;
- :mod:`~ddbsc.dynamics.analysis`: :func:`static_solve` and :func:`modes`.
"""
