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
    """One process, 'plant', that works for ``busy_for`` s of wall time: it uses a core
    (``runnable`` False) or waits for one (no CPU time, found runnable), then sleeps."""

    def __init__(self, busy_for, runnable=False):
        self.t0, self.busy_for, self.runnable = time.monotonic(), busy_for, runnable

    def cpu_state(self, name):
        t = time.monotonic() - self.t0
        if self.runnable:
            return 0.0, t < self.busy_for
        return min(t, self.busy_for), t < self.busy_for

    def check_alive(self):
        pass


@pytest.fixture
def short_windows(monkeypatch):
    monkeypatch.setattr(monitor_module, 'STARTUP_WINDOW', 0.3)
    monkeypatch.setattr(monitor_module, 'STARTUP_LIMIT', 30.0)


@pytest.mark.parametrize('runnable', [False, True], ids=['using a core', 'waiting for a core'])
def test_a_process_that_works_past_the_timeout_is_waited_for(short_windows, runnable):
    graph, t0 = _Graph(busy_for=10.0, runnable=runnable), time.monotonic()
    ok = Monitor.spin_until(_Spinner(), lambda: time.monotonic() - t0 > 2.0, 0.5, graph, 'the nodes',
                            starting=lambda: ['plant'])
    assert ok and time.monotonic() - t0 >= 2.0


def test_without_the_starting_processes_the_timeout_holds(short_windows):
    graph, t0 = _Graph(busy_for=10.0), time.monotonic()
    with pytest.raises(GraphError, match='timed out after 0.5 s waiting for the nodes$'):
        Monitor.spin_until(_Spinner(), lambda: time.monotonic() - t0 > 2.0, 0.5, graph, 'the nodes')


@pytest.mark.parametrize('runnable', [False, True], ids=['using a core', 'waiting for a core'])
def test_a_process_that_stops_working_ends_the_wait_after_a_window(short_windows, runnable):
    graph, t0 = _Graph(busy_for=1.5, runnable=runnable), time.monotonic()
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


def test_a_process_asleep_from_the_start_ends_the_wait_at_the_timeout(short_windows):
    # up and waiting, or stuck in a wait: not working, so the wait ends when it was to
    graph, t0 = _Graph(busy_for=0.0), time.monotonic()
    with pytest.raises(GraphError, match=r'timed out after 0.5 s waiting for the nodes \(no process'):
        Monitor.spin_until(_Spinner(), lambda: False, 0.5, graph, 'the nodes', starting=lambda: ['plant'])
    assert time.monotonic() - t0 < 0.5 + 0.5


def test_a_process_past_a_start_ups_cpu_time_is_running_not_starting(short_windows, monkeypatch):
    # it works (a graph running at full speed) but its node is still not seen: a discovery
    # problem, not a slow start; the wait ends at the timeout
    monkeypatch.setattr(monitor_module, 'STARTUP_CPU_BUDGET', 0.2)
    graph, t0 = _Graph(busy_for=100.0), time.monotonic()
    with pytest.raises(GraphError, match=r'timed out after 0.5 s waiting for the nodes'):
        Monitor.spin_until(_Spinner(), lambda: False, 0.5, graph, 'the nodes', starting=lambda: ['plant'])
    assert time.monotonic() - t0 < 0.5 + 0.5
