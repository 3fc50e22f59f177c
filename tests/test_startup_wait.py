"""The launcher's start-up waits (umis_control.monitor.Monitor.spin_until with ``starting``):
a process that is still starting and works (CPU time grows) is slow, not dead, and the wait
goes on; one that sits idle past the limit ends it, saying so. Without ROS: a stand-in executor
and graph (the CPU figures given)."""
import time

import pytest

import umis_control.monitor as monitor_module
from umis_control.monitor import GraphError, Monitor


class _Executor:
    def spin_once(self, timeout_sec):
        time.sleep(timeout_sec)


class _Spinner:
    executor = _Executor()


class _Graph:
    """One process, 'plant', that works (1 s of CPU per s) for ``busy_for`` s of wall time."""

    def __init__(self, busy_for):
        self.t0, self.busy_for = time.monotonic(), busy_for

    def cpu_seconds(self, name):
        return min(time.monotonic() - self.t0, self.busy_for)

    def check_alive(self):
        pass


@pytest.fixture
def short_windows(monkeypatch):
    monkeypatch.setattr(monitor_module, 'STARTUP_WINDOW', 0.3)
    monkeypatch.setattr(monitor_module, 'STARTUP_LIMIT', 30.0)


def test_a_process_that_works_past_the_timeout_is_waited_for(short_windows):
    graph, t0 = _Graph(busy_for=10.0), time.monotonic()
    ok = Monitor.spin_until(_Spinner(), lambda: time.monotonic() - t0 > 2.0, 0.5, graph, 'the nodes',
                            starting=lambda: ['plant'])
    assert ok and time.monotonic() - t0 >= 2.0


def test_without_the_starting_processes_the_timeout_holds(short_windows):
    graph, t0 = _Graph(busy_for=10.0), time.monotonic()
    with pytest.raises(GraphError, match='timed out after 0.5 s waiting for the nodes$'):
        Monitor.spin_until(_Spinner(), lambda: time.monotonic() - t0 > 2.0, 0.5, graph, 'the nodes')


def test_a_process_that_stops_working_ends_the_wait_after_a_window(short_windows):
    graph, t0 = _Graph(busy_for=1.5), time.monotonic()
    with pytest.raises(GraphError, match=r'the nodes \(no process of it working for 0.3 s\)'):
        Monitor.spin_until(_Spinner(), lambda: False, 0.5, graph, 'the nodes', starting=lambda: ['plant'])
    waited = time.monotonic() - t0
    assert 1.5 <= waited < 1.5 + 3 * 0.3 + 1.0, waited     # its work, then one idle window (two at most)


def test_the_limit_ends_a_wait_on_a_process_that_never_stops_working(monkeypatch):
    monkeypatch.setattr(monitor_module, 'STARTUP_WINDOW', 0.2)
    monkeypatch.setattr(monitor_module, 'STARTUP_LIMIT', 1.5)
    graph, t0 = _Graph(busy_for=100.0), time.monotonic()
    with pytest.raises(GraphError, match=r'timed out after 1\.[5-9]\d* s|timed out after 2\.\d* s'):
        Monitor.spin_until(_Spinner(), lambda: False, 0.3, graph, 'the nodes', starting=lambda: ['plant'])
    assert time.monotonic() - t0 < 1.5 + 0.2 + 1.0
