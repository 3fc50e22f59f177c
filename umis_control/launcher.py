"""Start the whole graph from a config, run a named move, shut down cleanly (`umis up`).

:class:`Graph` starts the plant, the joint boards, the controller and the trajectory node as
processes (``python -m`` of their modules: works for pip and colcon installs alike), waits
until every node is on the graph and the controller is holding, and ends every process it
started, by PID (SIGINT, then SIGTERM, then SIGKILL). The launcher's own node, which sends
goals and follows the graph, is :class:`umis_control.monitor.Monitor` (re-exported here).
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from typing import Optional

__all__ = ['GraphOptions', 'Graph', 'Monitor', 'MoveRecord', 'GraphError', 'started_graph']

from .graph_spec import (REALTIME_NICE, REALTIME_PRIORITY, RECORDER_LAG_CYCLES,  # noqa: E402,F401
                         GraphOptions, expected_node_names, graph_nodes, recorded_topics)
from .monitor import GraphError, Monitor, MoveRecord  # noqa: E402

def _ros_args(params: dict) -> list:
    args = ['--ros-args']
    for k, v in params.items():
        if isinstance(v, bool):
            v = 'true' if v else 'false'
        elif isinstance(v, str):
            v = json.dumps(v)            # a YAML string whatever it holds ('*', ':', '[', '')
        elif isinstance(v, (list, tuple)):
            ints = all(isinstance(x, int) and not isinstance(x, bool) for x in v)
            v = '[' + ', '.join(json.dumps(x) if isinstance(x, str) else str(int(x)) if ints
                                else repr(float(x)) for x in v) + ']'
        args += ['-p', f'{k}:={v}']
    return args


class Graph:
    """The emulated UMIS stack as child processes. Use as a context manager."""

    def __init__(self, options: GraphOptions, env: Optional[dict] = None):
        self.options = options
        from umis_msgs_py.liveness import with_liveness_profile
        self.env = with_liveness_profile(env if env is not None else os.environ)
        self.procs = {}
        self.log_dir = options.log_dir or tempfile.mkdtemp(prefix='umis_run_')
        os.makedirs(self.log_dir, exist_ok=True)
        self._logs = []

    def _start(self, name: str, module: str, params: dict, extra=()):
        log = open(os.path.join(self.log_dir, f'{name}.log'), 'w')
        self._logs.append(log)
        cmd = [sys.executable, '-m', module, *extra] + _ros_args(params)
        self.procs[name] = subprocess.Popen(cmd, env=self.env, stdout=log, stderr=subprocess.STDOUT)

    def start(self):
        """Start every node of the graph specification (umis_control.graph_spec), by PID."""
        report = os.path.join(self.log_dir, 'recorder.json') if self.options.record else ''
        if report:
            self.record_report = report
        specs = graph_nodes(self.options, recorder_report=report)
        for spec in specs:
            self._start(spec.name, spec.module, spec.params, spec.module_args)
        if self.options.mode == 'realtime':
            self._raise_priority([n.name for n in specs if n.realtime_class])

    def _raise_priority(self, names):
        """Real time: the control loop's processes before everything else on the machine (the
        real stack runs them on a real-time kernel); needs the right to lower nice values."""
        for name in names:
            p = self.procs.get(name)
            if p is None:
                continue
            try:               # every thread (the DDS threads too; later ones inherit it)
                for tid in [p.pid] + [int(t) for t in os.listdir(f'/proc/{p.pid}/task') if int(t) != p.pid]:
                    os.sched_setscheduler(tid, os.SCHED_RR, os.sched_param(REALTIME_PRIORITY))
                continue
            except (OSError, AttributeError):
                pass
            try:
                os.setpriority(os.PRIO_PROCESS, p.pid, REALTIME_NICE)
            except OSError as exc:
                print(f'[umis] real time: cannot raise the priority of {name} ({exc}); '
                      'late cycles are likelier', file=sys.stderr)

    def expected_nodes(self) -> list:
        return expected_node_names(self.options)

    def process_of(self, node: str) -> Optional[str]:
        """The process (its name in :attr:`procs`) that runs node ``node`` of /umis."""
        if node in self.procs:
            return node
        if node.startswith('joint_board_'):
            return 'joint_boards' if 'joint_boards' in self.procs else 'plant' if 'plant' in self.procs else None
        return None

    def cpu_state(self, name: str) -> tuple:
        """(CPU time used so far (user + system, s), runnable now (running or waiting for a
        core)) of process ``name``; (0.0, False) if unknown."""
        p = self.procs.get(name)
        if p is None:
            return 0.0, False
        try:
            with open(f'/proc/{p.pid}/stat') as f:
                fields = f.read().rsplit(')', 1)[1].split()
            return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK'), fields[0] == 'R'
        except (OSError, ValueError, IndexError):
            return 0.0, False

    def check_alive(self):
        for name, p in self.procs.items():
            if p.poll() is not None:
                raise GraphError(f'{name} exited with code {p.returncode}: {self.log_tail(name)}')

    def log_tail(self, name: str, chars: int = 1500) -> str:
        for f in self._logs:
            f.flush()
        try:
            with open(os.path.join(self.log_dir, f'{name}.log')) as f:
                return f.read()[-chars:].strip()
        except OSError:
            return ''

    def stop(self, timeout: float = 10.0):
        """End every process this graph started, by PID: SIGINT, SIGTERM, SIGKILL.

        The plant goes first: sim time stops at a cycle the whole graph ran, so no recording
        ends with cycles run while the others were already going (a shutdown's timing is the
        wall clock's). The recorder goes last, so that it holds everything the others published.
        """
        if 'plant' in self.procs:
            self._end([self.procs['plant']], timeout)
        others = [p for n, p in self.procs.items() if n not in ('recorder', 'plant')]
        self._end(others, timeout)
        if 'recorder' in self.procs:
            self._end([self.procs['recorder']], timeout)
        for f in self._logs:
            f.close()
        self._logs = []

    @staticmethod
    def _end(procs, timeout):
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for sig in (signal.SIGTERM, signal.SIGKILL):
            deadline = time.monotonic() + timeout
            for p in procs:
                try:
                    p.wait(timeout=max(0.1, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    pass
            alive = [p for p in procs if p.poll() is None]
            if not alive:
                break
            for p in alive:
                p.send_signal(sig)
        for p in procs:
            if p.poll() is None:
                p.wait(timeout=5)

    def recorder_counts(self) -> dict:
        """The recorder's counts at exit (after stop()); {} without a recorder."""
        import json
        try:
            with open(getattr(self, 'record_report', '')) as f:
                return json.load(f)
        except (OSError, ValueError):
            return {}

    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc):
        self.stop()
        return False


@contextmanager
def started_graph(options: GraphOptions, env: Optional[dict] = None, node_name: str = 'launcher',
                  record_signals: bool = True):
    """(graph, monitor, env): the graph started with the launcher's monitor on it; on exit,
    both ended and the domain released. ``env`` None: a ROS domain of its own and
    localhost-only discovery (umis_msgs_py.isolation; ``options.domain`` / ``options.network``
    override), announced on stderr; else ``env`` as it is (the caller isolates, as tests do)."""
    from umis_msgs_py.isolation import isolated_environment
    lease = None
    if env is None:
        env, lease = isolated_environment(dict(os.environ), options.domain, options.network)
        print(f'[umis] {lease.describe()}', file=sys.stderr, flush=True)
    graph = Graph(options, env)
    monitor = None
    try:
        graph.start()
        monitor = Monitor(node_name, record_signals=record_signals, env=env)
        yield graph, monitor, env
    finally:
        if monitor is not None:
            monitor.close()
        graph.stop()
        if lease is not None:
            lease.release()


