"""Controllers acting on measurements (never on the true state).

Interface (see :class:`~spinlin.sim.controllers.base.Controller`): ``period`` [s],
``initial_state(n)`` and ``command(t, y, state) -> (cmd, state)`` with ``y`` the
measured E-frame 14-state of ``n`` vehicles.  Fixed-axis commands are ``f_com``
[N] (shape (n, 1)); swashplateless commands are ``(alpha [rad], beta [rad],
rotor speed [rad/s])`` (shape (n, 3)); the actuator model applies the limits.
"""

from .base import Controller, thrust_vector_to_actuator
from .lqr_control import DiscreteLQRKalman, GroupedDiscreteLQRKalman, GroupedLQR, LQRController, attitude_only_model
from .mnv import GroupedMNV, MNVController

__all__ = ["Controller", "thrust_vector_to_actuator", "LQRController", "DiscreteLQRKalman", "GroupedDiscreteLQRKalman", "GroupedLQR", "attitude_only_model",
           "MNVController", "GroupedMNV"]
