"""Shared fixtures: the UMIS model, its URDF in pybullet, an isolated ROS environment; the
session's end: no process it started left behind, no hang at the interpreter's exit."""
import os
import random
import signal
import sys
import tempfile
import time

import numpy as np
import pytest

from umis_control.model import load_model
from umis_control.model.urdf import write_urdf

# Golden vectors of seed 001 (section 3.4, tables 8.1 and 10.1).
POSE_3_90 = (-0.5890, 0.0280, 0.6390, -1.0070, -1.5190, -2.6140)
JOINTS_3_91 = np.array([2.9677, 2.0966, -1.0120, -0.2599, 2.6127, 1.7645])
END_POSE_8_1 = (-0.7890, 0.0280, 0.6390, -1.0070, -1.5190, -2.6140)
END_JOINTS_10_1 = np.array([3.0355, 1.6388, -0.6859, -0.1032, 2.4934, 1.6193])


@pytest.fixture(scope='session')
def model():
    return load_model()


@pytest.fixture
def rng():
    return np.random.default_rng(20091)


def random_configuration(model, rng, margin=0.0):
    lo, hi = model.lower_limits + margin, model.upper_limits - margin
    return rng.uniform(lo, hi)


@pytest.fixture(scope='module')
def bullet(model):
    """(pybullet client, body id) of the generated URDF, torque-free, gravity as the model."""
    import pybullet
    with tempfile.TemporaryDirectory() as tmp:
        path = write_urdf(model.description, os.path.join(tmp, 'umis.urdf'))
        client = pybullet.connect(pybullet.DIRECT)
        try:
            pybullet.setGravity(*model.gravity, physicsClientId=client)
            body = pybullet.loadURDF(str(path), useFixedBase=True,
                                     flags=pybullet.URDF_USE_INERTIA_FROM_FILE,
                                     physicsClientId=client)
            yield client, body
        finally:
            pybullet.disconnect(client)


# A test that never returns (a deadlock inside the middleware's C code, where no Python signal
# handler runs: CI once hung on a participant's destruction in this process) ends the session
# after this long, with every thread's traceback in HUNG_TEST_REPORT, instead of
# holding CI to its 90 min. The longest test takes about 5 min on a loaded 2-core machine.
TEST_HARD_LIMIT_S = 1500
HUNG_TEST_REPORT = os.path.join(tempfile.gettempdir(), f'umis-hung-test-{os.getpid()}.txt')


@pytest.fixture(autouse=True)
def _hard_time_limit(request):
    import faulthandler
    report = open(HUNG_TEST_REPORT, 'w')
    report.write(f'{request.node.nodeid}: still running after {TEST_HARD_LIMIT_S} s; the threads:\n')
    report.flush()
    faulthandler.dump_traceback_later(TEST_HARD_LIMIT_S, exit=True, file=report)
    try:
        yield
    finally:
        faulthandler.cancel_dump_traceback_later()
        report.close()
        try:                        # it returned: nothing to report
            os.remove(HUNG_TEST_REPORT)
        except OSError:
            pass


# the tests' own domains (umis up's are 100..199), taken round robin from a point of the
# session's: each call of ros_test_env has one of its own. One domain for the whole session
# (as before) had a test's participants discover, or drop at their lease's end, those of the
# earlier tests' killed processes: CI hung once in Fast DDS destroying an in-process
# participant while its discovery thread took such a change (a deadlock of Fast DDS 2.14)
TEST_DOMAINS = tuple(range(30, 100)) + tuple(range(200, 233))
_domain_cursor = [random.Random(os.getpid()).randrange(len(TEST_DOMAINS))]
_test_leases = []          # held until the test that took them ends (module graphs: their
                           # participants' ports keep the domain busy after that)


def _test_domain(hold: bool = True) -> int:
    from umis_msgs_py.isolation import lease_domain
    start = _domain_cursor[0]
    order = TEST_DOMAINS[start:] + TEST_DOMAINS[:start]
    lease = lease_domain(candidates=order)     # free: no lock, no participant on this host
    _domain_cursor[0] = (TEST_DOMAINS.index(lease.domain) + 1) % len(TEST_DOMAINS)
    if hold:
        _test_leases.append(lease)
    else:
        lease.release()
    return lease.domain


@pytest.fixture(autouse=True)
def _release_test_domains():
    yield
    while _test_leases:
        _test_leases.pop().release()


def ros_test_env(hold: bool = True):
    """Environment for a test's ROS processes: a domain of its own (each call: a free one,
    not used lately in this session), localhost-only discovery. ``hold`` False: its lock is
    not kept (a ``umis up --domain`` the test starts takes it)."""
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(_test_domain(hold))
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['ROS_LOCALHOST_ONLY'] = '1'
    env['RMW_IMPLEMENTATION'] = 'rmw_fastrtps_cpp'
    env.pop('ROS_STATIC_PEERS', None)
    return env


# --- the session's end ---------------------------------------------------------------------
# CI once printed the whole summary (tests run in 18 min) and then did not end within its 90
# min: the pytest process did not exit, or a process it started (holding the output pipe)
# lived on. Every process a test starts inherits SESSION_MARK in its environment (the tests
# copy os.environ); at the end, those still alive are named in the summary and ended, by PID.
# Then the process exits with pytest's status at once: what is left (the middleware's threads
# and its teardown at the interpreter's exit) has nothing to report and must not hang the run.
SESSION_MARK = 'UMIS_TEST_SESSION'
_OUTERMOST = SESSION_MARK not in os.environ       # a pytest started by a test is not the session
if _OUTERMOST:
    os.environ[SESSION_MARK] = f'{os.getpid()}-{time.time_ns()}'
_session = {}


def session_processes():
    """(pid, command line) of the live processes that carry this session's mark, but this one."""
    mark = f'{SESSION_MARK}={os.environ[SESSION_MARK]}'.encode()
    found = []
    for entry in os.listdir('/proc'):
        if not entry.isdigit() or int(entry) == os.getpid():
            continue
        try:
            with open(f'/proc/{entry}/environ', 'rb') as f:
                if mark not in f.read().split(b'\0'):
                    continue
            with open(f'/proc/{entry}/cmdline', 'rb') as f:
                found.append((int(entry), f.read().replace(b'\0', b' ').decode(errors='replace').strip()))
        except OSError:                 # ended meanwhile, or not ours to read
            continue
    return found


def pytest_sessionstart(session):
    _session['session'] = session


def pytest_terminal_summary(terminalreporter):
    if not _OUTERMOST:
        return
    left = session_processes()
    if not left:
        return
    terminalreporter.section('processes the tests left running (ended now, by PID)', sep='-', red=True)
    for pid, cmdline in left:
        terminalreporter.write_line(f'{pid}: {cmdline[:300]}')
    for pid, _ in left:
        try:
            os.kill(pid, signal.SIGTERM)
        except OSError:
            pass
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline and session_processes():
        time.sleep(0.1)
    for pid, _ in session_processes():
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    session = _session.get('session')
    if not _OUTERMOST or session is None or os.environ.get('UMIS_TEST_NORMAL_EXIT') == '1':
        return
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(int(session.exitstatus))
