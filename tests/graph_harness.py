"""Start the live graph (plant + boards + test controller) as processes, and clean up."""
import json
import os
import subprocess
import sys
import tempfile

from conftest import ros_test_env

HERE = os.path.dirname(os.path.abspath(__file__))
BIN = os.path.dirname(sys.executable)


def _ros_params(params: dict) -> list:
    from umis_control.launcher import _ros_args
    return _ros_args(params)


def run_graph(*, until, plant=None, boards=None, controller=(), separate_boards=False,
              timeout=120.0, env=None):
    """Run plant, boards and the test controller until the plant reaches ``until`` (sim s).

    Returns the controller's recording (dict). Every process started is ended by its PID.
    """
    env = env or ros_test_env()
    plant_params = {'required_publishers': ['/umis/effort_command'], 'duration': until + 0.05}
    plant_params.update(plant or {})
    boards = {'wait_for_controller': True, **(boards or {})}     # the test controller always runs
    if separate_boards:                  # eight processes: give discovery more time to settle
        plant_params.setdefault('startup_settle', 2.0)
    procs = []
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, 'recording.json')
        try:
            logs = open(os.path.join(tmp, 'log.txt'), 'w')
            if separate_boards:
                for axis in range(1, 7):
                    procs.append(subprocess.Popen(
                        [os.path.join(BIN, 'joint_board')] + _ros_params({'axis': axis, **boards}),
                        env=env, stdout=logs, stderr=subprocess.STDOUT))
            else:
                procs.append(subprocess.Popen(
                    [os.path.join(BIN, 'joint_boards')] + _ros_params(boards),
                    env=env, stdout=logs, stderr=subprocess.STDOUT))
            ctl = subprocess.Popen([sys.executable, os.path.join(HERE, 'graph_controller_helper.py'),
                                    '--until', str(until), '--output', out, '--timeout', str(timeout),
                                    *controller], env=env, stdout=logs, stderr=subprocess.STDOUT)
            procs.append(ctl)
            procs.append(subprocess.Popen([os.path.join(BIN, 'plant')] + _ros_params(plant_params),
                                          env=env, stdout=logs, stderr=subprocess.STDOUT))
            ctl.wait(timeout=timeout + 30)
            logs.flush()
            with open(os.path.join(tmp, 'log.txt')) as f:
                log = f.read()
            assert os.path.exists(out), log[-3000:]
            with open(out) as f:
                data = json.load(f)
            data['log'] = log
            return data
        finally:
            for p in procs:
                if p.poll() is None:
                    p.terminate()
            for p in procs:
                try:
                    p.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait(timeout=10)
