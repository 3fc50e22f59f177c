"""Liveness of the graph's peers, apart from sim time (no ROS imports).

In lockstep every handshake waits in sim time for as long as the peer is alive; whether it is
alive is a question for the middleware, never for a wall-clock timeout on its data. A peer is
alive while its publisher is on the DDS graph. Fast DDS removes a participant that has not
announced itself for its lease duration: 20 s by default, 8 s with the profile shipped here
(:data:`PROFILE`), which every node of the package loads unless the user has a profile of
their own (``FASTRTPS_DEFAULT_PROFILES_FILE`` set). The announcements come from Fast DDS's
threads, not from the node's Python code, so a busy or starved node is never taken for dead.
"""
from __future__ import annotations

import os

__all__ = ['PROFILE', 'PROFILE_VARIABLE', 'LEASE_DURATION', 'use_liveness_profile',
           'with_liveness_profile']

PROFILE = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'data', 'fastdds_liveness.xml')
PROFILE_VARIABLE = 'FASTRTPS_DEFAULT_PROFILES_FILE'
LEASE_DURATION = 8.0           # s: a killed process leaves the graph within this (wall clock)
CHECK_PERIOD = 0.1             # s of wall time between liveness checks of a waiting handshake


def freeze_startup_objects():
    """Move every object made so far (modules, kernels, the node) out of the garbage
    collector's sight: a full collection then takes microseconds instead of the tens of
    milliseconds that would stall a 2.5 ms cycle (and trip a real-time watchdog)."""
    import gc
    gc.collect()
    gc.freeze()


def use_liveness_profile():
    """Load the package's participant profile in this process (before ``rclpy.init``)."""
    if os.path.exists(PROFILE):
        os.environ.setdefault(PROFILE_VARIABLE, PROFILE)


def with_liveness_profile(env: dict) -> dict:
    """``env`` for a child process, with the profile unless it names one of its own."""
    env = dict(env)
    if os.path.exists(PROFILE):
        env.setdefault(PROFILE_VARIABLE, PROFILE)
    return env
