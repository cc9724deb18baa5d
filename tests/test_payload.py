"""The point-mass payload scenario: the plant is heavier than the controller assumes."""

from __future__ import annotations

import numpy as np
import pytest

from pinstt.errors import ConfigError
from pinstt.systems.double_integrator import from_config

SYSTEM = {"model": "double_integrator", "velocity_limit": 2.0, "acceleration_limit": 4.0,
          "initial_state": [0.0, 0.0]}


def test_mass_ratio_scales_the_acceleration() -> None:
    plant = from_config(SYSTEM, {"disturbance": "none", "mass_ratio": 2.0})
    plant.step(np.array([[4.0, -2.0]]), 0.5, 0.0)
    meas = plant.measure()
    assert np.allclose(meas.v, [[1.0, -0.5]])  # u / 2 * dt
    assert plant.describe()["mass_ratio"] == 2.0


def test_bad_mass_ratio_is_refused() -> None:
    with pytest.raises(ConfigError, match="mass_ratio"):
        from_config(SYSTEM, {"mass_ratio": 0})
