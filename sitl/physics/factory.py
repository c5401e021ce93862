"""The plant factory: a scenario's plant (or a default one), its disturbance and the wind's drag.

Used by the simulator process (:mod:`sitl.runtime.server`), the in-process
runs (:mod:`sitl.paper`, :mod:`sitl.paper_noise`), the benchmarks and the
tests, so every run builds the same plant from the same options.
"""

from __future__ import annotations

__all__ = ["build_plant"]


def build_plant(scenario=None, *, disturbance: str = "none", ground: bool = True,
                plant_dt: float = 0.001, wind=None, drag=None, home_alt: float = 488.0, seed: int = 0):
    """The plant of ``scenario`` (a :class:`controller.scenario.Scenario`), or a default one.

    Without a scenario: the default :class:`VehicleModel`, at rest on the
    ground at the origin, ``disturbance`` "none" or "paper". With an active
    ``wind`` (:class:`sitl.physics.wind.WindParams`) the disturbance also
    carries the drag of the wind (:class:`sitl.physics.disturbances.WindDisturbance`,
    ``drag`` its coefficients, ``home_alt`` m AMSL for the air density).
    ``seed``: the seed of the plant's own random draws, kept as ``plant.rng``
    (a :class:`numpy.random.Generator`; the shipped disturbances draw none:
    sensors and turbulence draw from :class:`sitl.sensors.noise.NoiseBank`).
    """
    import numpy as np

    from controller.model.vehicle import VehicleModel
    from sitl.physics.disturbances import NoDisturbance, PaperDisturbance, WindDisturbance, from_spec
    from sitl.physics.ground import Ground
    from sitl.physics.plant import Plant
    from sitl.physics.wind import DragParams

    if scenario is not None:
        model, dist = scenario.vehicle, from_spec(scenario.disturbance)
    else:
        model, dist = VehicleModel(), {"none": NoDisturbance, "paper": PaperDisturbance}[disturbance]()
    if wind is not None and wind.active:
        dist = WindDisturbance(dist, drag if drag is not None else DragParams(), model.mass, home_alt)
    if scenario is not None:
        plant = Plant.from_scenario(scenario, disturbance=dist)
    else:
        plant = Plant(model, disturbance=dist, ground=Ground() if ground else None, dt=plant_dt)
    plant.seed = int(seed)
    plant.rng = np.random.default_rng(int(seed))
    return plant
