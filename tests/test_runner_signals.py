"""How the processes take Ctrl-C and SIGTERM (umis_msgs_py.runner), each in a child process of
its own so that the test session's handlers stay as they are: a node's StopRequest (one stop
for signals in quick succession, an insisting one later), and a launcher's interrupt (a
KeyboardInterrupt in its main thread for either signal)."""
import subprocess
import sys
import textwrap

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
