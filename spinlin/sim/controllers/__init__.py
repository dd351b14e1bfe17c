"""Controllers acting on measurements (never on the true state).

Interface (see :class:`~spinlin.sim.controllers.base.Controller`, the base class of every
controller here): ``period`` [s], ``initial_state(n)``, ``command(t, y, state) -> (cmd, state)``
with ``y`` the measured E-frame 14-state of ``n`` vehicles, and ``saturation_flags(state)``
(default None: the controller does not clamp its own commands).  Fixed-axis commands are ``f_com``
[N] (shape (n, 1)); swashplateless commands are ``(alpha [rad], beta [rad],
rotor speed [rad/s])`` (shape (n, 3)); the actuator model applies the limits.
"""

from .base import Controller, clamp_flags, thrust_vector_to_actuator
from .lqr_control import (DiscreteLQRKalman, GroupedDiscreteLQR, GroupedDiscreteLQRKalman, GroupedLQR, LQRController,
                          attitude_only_model)
from .estimators import GroupedDiscreteLQRMeasured, GroupedMultirateLQRKalman
from .mnv import GroupedMNV, MNVController
from .mnv_reference import ReferenceMNV, SampleSchedule

__all__ = ["Controller", "clamp_flags", "thrust_vector_to_actuator", "LQRController", "DiscreteLQRKalman",
           "GroupedDiscreteLQR", "GroupedDiscreteLQRKalman", "GroupedDiscreteLQRMeasured", "GroupedMultirateLQRKalman",
           "GroupedLQR", "attitude_only_model", "MNVController", "GroupedMNV",
           "ReferenceMNV", "SampleSchedule"]
