"""The boards of one process as one EtherCAT segment, without ROS (umis_sim.joint_board_node).

One plant frame in, dispatched to every board; one combined report out once every board has
reported the frame; one combined drive out once every board has answered the same cycle. The
boards compute exactly what they compute alone: only the messages are merged (for six axes,
12 fewer messages per cycle each way).
"""
from __future__ import annotations

from typing import List, Optional, Tuple

__all__ = ['BusSegment']


class BusSegment:
    def __init__(self, dof: int):
        self.dof = dof
        self._reports = {}
        self._drives = {}
        self._in_frame = False

    def begin_frame(self):
        """A plant frame is being dispatched: drives wait for its end (one message)."""
        self._reports = {}
        self._in_frame = True

    def end_frame(self) -> Tuple[Optional[List[tuple]], Optional[Tuple[int, list]]]:
        """(reports, drive): every board's (position, velocity, effort) in axis order, or None
        if one has not reported; the combined drive, if every board has answered."""
        self._in_frame = False
        reports = None
        if len(self._reports) == self.dof:
            reports = [self._reports[a] for a in range(1, self.dof + 1)]
        return reports, self._complete_drive()

    def report(self, axis: int, position: float, velocity: float, effort: float):
        self._reports[axis] = (float(position), float(velocity), float(effort))

    def drive(self, axis: int, cycle: int, data: list) -> Optional[Tuple[int, list]]:
        """A board's drive; the combined (cycle, data) when it completes one (outside a frame:
        a command released it)."""
        self._drives[axis] = (cycle, data)
        return None if self._in_frame else self._complete_drive()

    def _complete_drive(self) -> Optional[Tuple[int, list]]:
        if len(self._drives) < self.dof:
            return None
        cycles = {c for c, _ in self._drives.values()}
        if len(cycles) != 1:
            newest = max(cycles)            # a board still answers an older cycle: wait for it
            self._drives = {a: v for a, v in self._drives.items() if v[0] == newest}
            return None
        data = []
        for a in range(1, self.dof + 1):
            data.extend(self._drives[a][1])
        self._drives = {}
        return cycles.pop(), data
