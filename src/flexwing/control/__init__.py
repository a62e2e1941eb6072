"""flexwing.control: active control on the free-flight linear model (issue 15, docs/control.md).

``plant`` (named sensors, servo actuators and their limits on the coupled model of Eq. 9),
``design`` (the balanced design model, LQG and static output-feedback designs), ``controller``
(the Controller and its .npz / .mat files), ``closed_loop`` (stability over speed through the
shared crossing stage, margins per loop, actuator demand), ``loops`` (frequency responses,
disk margins).
"""
