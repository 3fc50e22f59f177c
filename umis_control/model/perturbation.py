"""A seeded random perturbation of link masses and inertias (the seed's simulations, §9.2).

The model then differs from the 'real' arm as it did in the seed's simulation: the plant is
built from the perturbed description, the controller from the nominal one.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from .description import RobotDescription

__all__ = ['perturb_description']


def perturb_description(description: RobotDescription, percent: float,
                        seed: int = 0) -> RobotDescription:
    """Each link's (and loop body's) mass and inertia scaled by its own factor (1 + u), u
    uniform in +-percent%.

    The inertia is scaled as a whole, so it stays symmetric positive definite and keeps the
    triangle inequality; centres of mass are kept. ``percent = 0`` returns the description.
    """
    if not (0.0 <= percent < 100.0):
        raise ValueError(f'perturbation percent: must be in [0, 100), got {percent!r}')
    if percent == 0.0:
        return description
    rng = np.random.default_rng(seed)
    bodies = []
    for body in description.links + description.loop_bodies:    # links first: same draws
        mass_factor, inertia_factor = 1.0 + rng.uniform(-percent, percent, 2) / 100.0
        inertia = tuple(tuple(v * inertia_factor for v in row) for row in body.inertia)
        bodies.append(dataclasses.replace(body, mass=body.mass * mass_factor, inertia=inertia))
    n = len(description.links)
    return dataclasses.replace(description, links=tuple(bodies[:n]),
                               loop_bodies=tuple(bodies[n:]),
                               source=f'{description.source} (perturbed +-{percent:g}%, seed {seed})')
