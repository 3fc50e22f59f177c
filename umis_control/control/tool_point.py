"""The tool point of the controller's model in a hot loop: one compiled call, no checks.

The supervisor's tool-deviation check (twice per tracked cycle), the in-process loop's
recording and the controller node's measured tool pose ask for the tool of a float array of
dof joint values (already checked by the cycle). :class:`ToolPoint` gives the numbers of
``umis_control.model.tool_pose`` bit for bit (the same kernel, ``_kernels.link_frames_into``),
without its checks and allocation of every frame; a coupled chain (no standard DH kernel)
falls back to ``tool_pose`` itself.
"""
from __future__ import annotations

import numpy as np

from umis_control.model import tool_pose as _tool_pose

from . import _cycle_kernels as kernels

__all__ = ['ToolPoint']


class ToolPoint:
    """``tool(q)``: the tool point (3,) in the base frame (m), a new array."""

    def __init__(self, model):
        self.model = model
        self.compiled = model.is_standard_serial
        self.arrays = (model.alpha, model.a, model.d, model.tool_transform)
        n = model.dof
        self.frames = np.zeros((n + 2, 4, 4))   # the kernel's scratch (zero where never written)

    def __call__(self, q) -> np.ndarray:
        if not self.compiled:
            return _tool_pose(self.model, q)[:3, 3].copy()
        return kernels.tool_point(*self.arrays, np.asarray(q, dtype=float), self.frames)

    def pose(self, q) -> np.ndarray:
        """The tool's 4x4 pose (``tool_pose``), a new array."""
        if not self.compiled:
            return _tool_pose(self.model, q)
        return kernels.tool_pose(*self.arrays, np.asarray(q, dtype=float), self.frames)
