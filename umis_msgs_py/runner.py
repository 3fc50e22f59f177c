"""The main loop every simple node shares: init, build, spin with a timeout, clean up."""
from __future__ import annotations

import signal
import sys
import time

from .params import StartupError


class StopRequest:
    """Ctrl-C (SIGINT) or SIGTERM asked the process to end: its loop leaves at its next turn
    and the nodes are destroyed while the context is still valid. (rclpy's own handlers shut
    the context down at once, under whatever callback runs: the events executor then logged
    "[FATAL] Exception in 'timers' callback: ... publisher's context is invalid" at almost
    every Ctrl-C.) Signals in quick succession are one request (a process group's SIGINT and
    the launcher's own, for the same stop); one :data:`INSIST_AFTER` s or more after the first
    (a node that has not ended: Ctrl-C again, the launcher's SIGTERM after 10 s) raises
    KeyboardInterrupt, as before (a callback that does not return, a long plan, still ends)."""

    INSIST_AFTER = 3.0          # s of wall time: a signal later than this insists

    def __init__(self):
        self.requested = False
        self.first_at = None

    def install(self) -> 'StopRequest':
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._on_signal)
        return self

    def _on_signal(self, signum, frame):
        now = time.monotonic()
        if self.requested and now - self.first_at >= self.INSIST_AFTER:
            raise KeyboardInterrupt
        if not self.requested:
            self.requested, self.first_at = True, now


class _Interrupt:
    requested = False           # a signal came: the next turn out of a spin raises
    in_spin = 0                 # inside the executor's C++ code (a callback it calls)


def _interrupt(signum, frame):
    _Interrupt.requested = True
    if not _Interrupt.in_spin:
        raise KeyboardInterrupt
    # inside spin_once: a KeyboardInterrupt raised in a callback the executor calls comes out
    # of pybind11 as "RuntimeError: Unable to convert call argument" (CI: `umis up --serve`
    # exited 1 at Ctrl-C); spin_once_interruptible raises it once the spin has returned


def spin_once_interruptible(executor, timeout_sec: float):
    """``executor.spin_once`` where Ctrl-C or SIGTERM (:func:`interrupt_on_signals`) comes out
    as a KeyboardInterrupt after the spin has returned, never inside the executor."""
    _Interrupt.in_spin += 1
    try:
        executor.spin_once(timeout_sec=timeout_sec)
    finally:
        _Interrupt.in_spin -= 1
    if _Interrupt.requested:
        raise KeyboardInterrupt


def interrupt_on_signals():
    """SIGINT and SIGTERM raise KeyboardInterrupt in the main thread (a launcher's way: it
    stops what it started, then itself), outside the executor (:func:`spin_once_interruptible`).
    Only from the main thread, and only where the handler is still the default one (a host
    such as pytest keeps its own)."""
    import threading
    if threading.current_thread() is not threading.main_thread():
        return
    for sig, default in ((signal.SIGINT, signal.default_int_handler), (signal.SIGTERM, signal.SIG_DFL)):
        if signal.getsignal(sig) is default:
            signal.signal(sig, _interrupt)


def init_ros(args=None) -> StopRequest:
    """``rclpy.init`` without rclpy's signal handlers, and the process's :class:`StopRequest`."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    return StopRequest().install()


def spin_node(factory, label: str, on_exit=None, args=None) -> int:
    """Build the node with ``factory()`` and spin it (EventsExecutor, finite timeouts).

    A StartupError (bad parameter or config) prints ``<label>: cannot start: <reason>``
    and returns 2; Ctrl-C and external shutdown end it cleanly (0). ``on_exit(node)`` runs
    before the node is destroyed.
    """
    if on_exit is None:
        return spin_nodes(lambda: [factory()], label, args=args)
    return spin_nodes(lambda: [factory()], label, args=args,
                      on_exit=lambda nodes: on_exit(nodes[0]))


def spin_nodes(factory, label: str, on_exit=None, args=None) -> int:
    """As :func:`spin_node`, for the nodes of one process: ``factory()`` returns them (a
    list; if it raises, the nodes it made are not reachable: it must clean up itself or
    append to the list it returns), all on one executor."""
    from .liveness import freeze_startup_objects, use_liveness_profile
    use_liveness_profile()            # before the participant exists
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.experimental.events_executor import EventsExecutor
    stop = init_ros(args)
    nodes = []
    try:
        nodes = factory()
        executor = EventsExecutor()
        for node in nodes:
            executor.add_node(node)
        freeze_startup_objects()
        while rclpy.ok() and not stop.requested:
            executor.spin_once(timeout_sec=0.05)   # never without a timeout (rclpy 7.1.6 bug)
    except StartupError as exc:
        print(f'{label}: cannot start: {exc}', file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if rclpy.ok():
            raise
        # the context was shut down (SIGINT, SIGTERM) while the executor or a callback was
        # using it: rclpy then raises RuntimeError or RCLError from inside; a clean end
    finally:
        if nodes and on_exit is not None:
            on_exit(nodes)
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


def log(logger, level: str, text: str, throttled: bool = False):
    """Log ``text`` at ``level`` ('error', 'warn' or 'info'; ``throttled``: at most once a
    second). rclpy ties a severity and its filters to the line that calls the logger and
    refuses a change there: one line per (level, throttled) here."""
    if throttled:
        if level == 'error':
            logger.error(text, throttle_duration_sec=1.0)
        elif level == 'warn':
            logger.warn(text, throttle_duration_sec=1.0)
        else:
            logger.info(text, throttle_duration_sec=1.0)
    elif level == 'error':
        logger.error(text)
    elif level == 'warn':
        logger.warn(text)
    else:
        logger.info(text)
