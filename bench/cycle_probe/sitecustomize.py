"""Per-process time accounting for bench/bench_cycle_budget.py (not part of the package).

Python imports ``sitecustomize`` at start-up from sys.path; the benchmark puts this folder on
the PYTHONPATH of the graph's processes and sets UMIS_CYCLE_PROBE to a folder. Then, in each
process, rclpy's ``Publisher.publish`` and every subscription, timer and service callback are
wrapped to accumulate the main thread's CPU time (``time.thread_time``) spent in them, and
SIGUSR1 writes a snapshot of the counters (with the process's total CPU time and the wall
clock) to ``UMIS_CYCLE_PROBE/<pid>.jsonl``. Nothing is changed in what the node computes or
publishes. Without UMIS_CYCLE_PROBE this file does nothing.
"""
import os

if os.environ.get('UMIS_CYCLE_PROBE'):
    import json
    import signal
    import sys
    import time

    _folder = os.environ['UMIS_CYCLE_PROBE']
    _acc = {'publish': 0.0, 'callbacks': 0.0, 'spin': 0.0, 'publish_calls': 0,
            'callback_calls': 0}
    _depth = [0]                      # callbacks nested in callbacks count once

    def _timed_callback(fn):
        def wrapper(*args, **kwargs):
            if _depth[0]:
                return fn(*args, **kwargs)
            _depth[0] += 1
            t0 = time.thread_time()
            try:
                return fn(*args, **kwargs)
            finally:
                _acc['callbacks'] += time.thread_time() - t0
                _acc['callback_calls'] += 1
                _depth[0] -= 1
        return wrapper

    def _snapshot(signum=None, frame=None):
        row = dict(_acc, main_thread_cpu=time.thread_time(), process_cpu=time.process_time(),
                   wall=time.monotonic(), argv=sys.argv[1:3])
        with open(os.path.join(_folder, f'{os.getpid()}.jsonl'), 'a') as f:
            f.write(json.dumps(row) + '\n')

    class _TimedExecutor:
        """The EventsExecutor (a pybind object) with its spin_once timed."""

        def __init__(self, executor):
            self._executor = executor

        def spin_once(self, *args, **kwargs):
            t0 = time.thread_time()
            try:
                return self._executor.spin_once(*args, **kwargs)
            finally:
                _acc['spin'] += time.thread_time() - t0

        def __getattr__(self, name):
            return getattr(self._executor, name)

    def _install():
        import rclpy.experimental.events_executor as events_executor
        import rclpy.node
        import rclpy.publisher

        make_executor = events_executor.EventsExecutor
        events_executor.EventsExecutor = lambda **kwargs: _TimedExecutor(make_executor(**kwargs))

        original_publish = rclpy.publisher.Publisher.publish

        def publish(self, msg):
            t0 = time.thread_time()
            try:
                return original_publish(self, msg)
            finally:
                _acc['publish'] += time.thread_time() - t0
                _acc['publish_calls'] += 1
        rclpy.publisher.Publisher.publish = publish

        for name, position in (('create_subscription', 2), ('create_timer', 1),
                               ('create_service', 2)):
            original = getattr(rclpy.node.Node, name)

            def patched(self, *args, _original=original, _position=position, **kwargs):
                args = list(args)
                if len(args) > _position:
                    args[_position] = _timed_callback(args[_position])
                elif 'callback' in kwargs:
                    kwargs['callback'] = _timed_callback(kwargs['callback'])
                return _original(self, *args, **kwargs)
            setattr(rclpy.node.Node, name, patched)

    _install()
    signal.signal(signal.SIGUSR1, _snapshot)
