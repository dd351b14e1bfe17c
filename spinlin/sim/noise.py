"""Simulation noise models from the SPEC §5 noise description.

:class:`spinlin.analysis.saturation.NoiseModel` holds the noise sigmas of the covariance
analysis (Zhang2019 (47)-(54)) and lives in the analysis layer; the simulation's
:class:`~spinlin.sim.simulation.SensorModel` and :class:`~spinlin.sim.simulation.ActuatorModel`
live here in the sim layer, which may import the analysis layer but not the other way round.
These two converters are therefore functions of this module rather than ``NoiseModel`` methods.
"""

from __future__ import annotations

from ..analysis.saturation import NoiseModel
from .simulation import ActuatorModel, SensorModel

__all__ = ["sensor_model", "actuator_model"]


def sensor_model(noise: NoiseModel = NoiseModel(), **changes) -> SensorModel:
    """Measurement noise of ``noise`` as a :class:`~spinlin.sim.simulation.SensorModel`.

    Parameters
    ----------
    noise : NoiseModel
        Sigmas of position [m], roll/pitch attitude [rad], body rates [rad/s] and motor force [N]
        (SPEC §5 defaults).  The velocity is not measured (Zhang2019 (48)): ``sigma_velocity = 0``.
    **changes
        Further :class:`SensorModel` fields, e.g. ``spin_error`` [rad], ``spin_drift`` [rad/s].

    Returns
    -------
    SensorModel
    """
    return SensorModel(sigma_position=noise.sigma_position, sigma_attitude=noise.sigma_attitude,
                       sigma_rates=noise.sigma_rates, sigma_motor=noise.sigma_motor, **changes)


def actuator_model(noise: NoiseModel = NoiseModel(), **changes) -> ActuatorModel:
    """Actuator noise of ``noise`` as an :class:`~spinlin.sim.simulation.ActuatorModel`.

    Parameters
    ----------
    noise : NoiseModel
        ``sigma_actuator`` [N] is the additive thrust noise of Zhang2019 (50).
    **changes
        Further :class:`ActuatorModel` fields, e.g. ``direction_delay`` (SPEC §7 item 3).

    Returns
    -------
    ActuatorModel
    """
    return ActuatorModel(sigma=noise.sigma_actuator, **changes)
