"""Transitional converters (kept until the design-map module split lands): use
:meth:`spinlin.model.noise.NoiseModel.sensor` and :meth:`~spinlin.model.noise.NoiseModel.actuator`."""

from __future__ import annotations

from ..model.noise import ActuatorModel, NoiseModel, SensorModel

__all__ = ["sensor_model", "actuator_model"]


def sensor_model(noise: NoiseModel = NoiseModel(), **changes) -> SensorModel:
    """``noise.sensor(**changes)``."""
    return noise.sensor(**changes)


def actuator_model(noise: NoiseModel = NoiseModel(), **changes) -> ActuatorModel:
    """``noise.actuator(**changes)``."""
    return noise.actuator(**changes)
