"""Fault injection on the link between the controller and one board, without ROS.

The EtherCAT frame of the real robot can lose or repeat a datagram, arrive late, and an
encoder can glitch. :class:`LinkFaults` says how often (seeded: the same seed gives the same
faults at the same cycles, whatever the load, since commands reach a board in cycle order);
:class:`FaultyLink` applies them to the commands a board receives and to its encoder samples.
With the defaults it changes nothing.
"""
from __future__ import annotations

import random
from collections import deque
from dataclasses import dataclass

__all__ = ['LinkFaults', 'FaultyLink']


@dataclass(frozen=True)
class LinkFaults:
    drop_rate: float = 0.0        # probability that a command is lost on the bus
    duplicate_rate: float = 0.0   # probability that a command is delivered twice
    delay_cycles: int = 0         # a command reaches the board this many commands late
    seed: int = 0
    glitch_time: float = -1.0     # sim s of one encoder glitch (< 0: none)
    glitch_counts: int = 0        # its size, in encoder counts
    from_time: float = 0.0        # sim s from which commands are dropped, repeated, delayed

    def __post_init__(self):
        for name in ('drop_rate', 'duplicate_rate'):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f'{name}: must be in [0, 1], got {v}')
        if not 0 <= self.delay_cycles <= 100:
            raise ValueError(f'delay_cycles: must be in 0..100, got {self.delay_cycles}')

    @property
    def active(self) -> bool:
        return bool(self.drop_rate or self.duplicate_rate or self.delay_cycles
                    or (self.glitch_time >= 0 and self.glitch_counts))


class FaultyLink:
    """One board's side of the bus. Counts what it did, for the board's diagnostics."""

    def __init__(self, faults: LinkFaults, axis: int):
        self.faults = faults
        self._rng = random.Random(faults.seed * 1000 + axis)
        self._late = deque()
        self._glitched = False
        self.dropped = 0
        self.duplicated = 0
        self.glitches = 0

    def deliver(self, stamp: float, command) -> list:
        """The (stamp, command) pairs the board receives now, in order, for one sent."""
        f = self.faults
        if not f.active or (stamp < f.from_time - 1e-12 and not self._late):
            return [(stamp, command)]
        if f.drop_rate and self._rng.random() < f.drop_rate:
            self.dropped += 1
            return []
        self._late.append((stamp, command))
        if len(self._late) <= f.delay_cycles:
            return []
        out = [self._late.popleft()]
        if f.duplicate_rate and self._rng.random() < f.duplicate_rate:
            self.duplicated += 1
            out.append(out[0])
        return out

    def encoder(self, cycle_time: float, positions, resolution: float):
        """The encoder samples of one cycle, with the glitch on the first cycle at or past
        ``glitch_time`` (its last sample, the one the board reports)."""
        f = self.faults
        if self._glitched or f.glitch_time < 0 or not f.glitch_counts or cycle_time < f.glitch_time - 1e-12:
            return positions
        self._glitched = True
        self.glitches += 1
        out = list(positions)
        out[-1] += f.glitch_counts * resolution
        return out
