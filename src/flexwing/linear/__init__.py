"""flexwing.linear: the coupled linear aeroelastic model about a reference state (Eqs. 6-13).

``linear_uvlm`` (frozen-geometry UVLM, Eqs. 7-8), ``linear_beam`` / ``newmark_state_space``
(Eq. 6 and its Newmark-beta discretisation), ``coupled_model`` (the speed-independent coupled
model: ``.state_space(V, rho)`` the full-order discrete model of Eq. 9, ``.dynamic_matrix`` its
exact frequency-domain form) and ``DiscreteStateSpace`` (named, python-control, .npz/.mat).
"""

from flexwing.linear.assemble import CoupledModel, coupled_model
from flexwing.linear.beam import LinearBeam, linear_beam, newmark_state_space
from flexwing.linear.statespace import DiscreteStateSpace, continuous_eigenvalues, frequency_damping
from flexwing.linear.uvlm import LinearUVLM, linear_uvlm

__all__ = [
    "CoupledModel",
    "DiscreteStateSpace",
    "LinearBeam",
    "LinearUVLM",
    "continuous_eigenvalues",
    "coupled_model",
    "frequency_damping",
    "linear_beam",
    "linear_uvlm",
    "newmark_state_space",
]
