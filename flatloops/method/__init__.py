"""The method: successive loops on a triangular model, and the arithmetic it is written in.

- :mod:`~flatloops.method.loops`: the n-stage law and its gain conditions (the paper's Eqs.);
- :mod:`~flatloops.method.gains`: the diagonal gains K1..Kn;
- :mod:`~flatloops.method.kinematics`: stage-1 maps (identity, the planar rotation);
- :mod:`~flatloops.method.attitude`: the six-degree-of-freedom kinematics (Euler angles);
- :mod:`~flatloops.method.allocation`: thrust allocation (generalized force to thrusters);
- :mod:`~flatloops.method.observers`: the disturbance observer;
- :mod:`~flatloops.method.columns`: arithmetic on one copy or on columns of many.
"""

from flatloops.method.gains import Gains
from flatloops.method.loops import chain_gain_condition, lyapunov_gain_condition, successive_loops

__all__ = ["Gains", "chain_gain_condition", "lyapunov_gain_condition", "successive_loops"]
