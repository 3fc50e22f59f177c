"""How the processes take Ctrl-C and SIGTERM (umis_msgs_py.runner), each in a child process of
its own so that the test session's handlers stay as they are: a node's StopRequest (one stop
for signals in quick succession, an insisting one later), and a launcher's interrupt (a
KeyboardInterrupt in its main thread for either signal)."""
import subprocess
import sys
import textwrap

import pytest

NODE = textwrap.dedent('''
    import os, signal, time
    from umis_msgs_py.runner import StopRequest
    StopRequest.INSIST_AFTER = {insist}
    stop = StopRequest().install()
    try:
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)
        print('requested', stop.requested, flush=True)
        time.sleep({pause})
        os.kill(os.getpid(), signal.{second})
        time.sleep(0.05)
        print('went on', flush=True)
    except KeyboardInterrupt:
        print('interrupted', flush=True)
''')

LAUNCHER = textwrap.dedent('''
    import os, signal, time
    from umis_msgs_py.runner import interrupt_on_signals
    interrupt_on_signals()
    try:
        os.kill(os.getpid(), signal.{sig})
        time.sleep(2)
        print('not interrupted', flush=True)
    except KeyboardInterrupt:
        print('interrupted', flush=True)
''')


def _run(code: str) -> list:
    r = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=30)
    assert r.returncode == 0, r.stderr
    return r.stdout.split('\n')[:-1]


def test_a_second_signal_soon_after_the_first_is_the_same_stop():
    # the process group's SIGINT and the launcher's own: the node ends at its next turn
    assert _run(NODE.format(insist=3.0, pause=0.0, second='SIGTERM')) == ['requested True', 'went on']


def test_a_signal_after_the_insist_time_interrupts_the_node():
    # Ctrl-C again on a node that has not ended (or the launcher's SIGTERM after 10 s)
    assert _run(NODE.format(insist=0.2, pause=0.3, second='SIGINT')) == ['requested True', 'interrupted']


def test_the_launcher_takes_sigint_and_sigterm_as_an_interrupt():
    for sig in ('SIGINT', 'SIGTERM'):
        assert _run(LAUNCHER.format(sig=sig)) == ['interrupted'], sig


INSIDE_SPIN = textwrap.dedent('''
    import os, signal
    from umis_msgs_py.runner import interrupt_on_signals, spin_once_interruptible
    interrupt_on_signals()

    class Executor:                   # a spin whose callback takes the signal
        def spin_once(self, timeout_sec):
            os.kill(os.getpid(), signal.{sig})
            print('callback returned', flush=True)
    try:
        spin_once_interruptible(Executor(), 0.01)
        print('not interrupted', flush=True)
    except KeyboardInterrupt:
        print('interrupted', flush=True)
''')


def test_the_launcher_interrupt_comes_out_after_the_spin_never_inside_it():
    # raised inside the executor's callback it came out of pybind11 as a RuntimeError and
    # `umis up --serve` exited 1 at Ctrl-C (CI)
    for sig in ('SIGINT', 'SIGTERM'):
        assert _run(INSIDE_SPIN.format(sig=sig)) == ['callback returned', 'interrupted'], sig


@pytest.mark.graph            # a ROS participant (on a leased domain of its own, nobody else on it)
@pytest.mark.parametrize('command', [['move', 'reference', '--wait', '60'], ['pose', '--watch', '--wait', '60']])
def test_ctrl_c_ends_an_operator_command_that_waits_for_a_graph(command):
    """An operator command waiting for a graph (here: none on its domain) ends at Ctrl-C, exit
    130, saying so (not that nodes were stopped: it started none)."""
    import os
    import signal
    import time
    from umis_msgs_py.isolation import lease_domain
    lease = lease_domain()
    try:
        env = dict(os.environ, ROS_DOMAIN_ID=str(lease.domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
        p = subprocess.Popen([sys.executable, '-m', 'umis_control.cli', *command], env=env, text=True,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
        try:
            time.sleep(4.0)                  # up and waiting (rclpy's start-up: about 1 s)
            assert p.poll() is None, p.communicate()
            p.send_signal(signal.SIGINT)
            out, err = p.communicate(timeout=15)
        finally:
            if p.poll() is None:
                p.kill()
                p.wait()
    finally:
        lease.release()
    assert p.returncode == 130, (out, err)
    assert f'umis {command[0]}: interrupted' in err and 'node started' not in err and 'Traceback' not in err, err
