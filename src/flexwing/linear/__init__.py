"""flexwing.linear: the coupled linear aeroelastic model about a reference state (Eqs. 6-13).

``uvlm.linear_uvlm`` (frozen-geometry UVLM, Eqs. 7-8), ``beam.linear_beam`` /
``beam.newmark_state_space`` (Eq. 6 and its Newmark-beta discretisation),
``assemble.coupled_model`` (the speed-independent coupled model: ``.state_space(V, rho)`` the
full-order discrete model of Eq. 9, ``.dynamic_matrix`` its exact frequency-domain form) and
``statespace.DiscreteStateSpace`` (named, python-control, .npz/.mat).
"""
