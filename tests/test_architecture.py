"""The rooms of docs/architecture.md: the cores import no ROS (they run where rclpy is absent)."""
import subprocess
import sys

CORES = ['umis_control.model', 'umis_control.model.payload', 'umis_control.trajectory',
         'umis_control.control', 'umis_control.control.cycle', 'umis_control.control.plausibility',
         'umis_control.analysis', 'umis_control.graph_spec', 'umis_sim.plant', 'umis_sim.board',
         'umis_sim.closed_chain', 'umis_sim.board_cycle', 'umis_sim.lockstep', 'umis_sim.injection',
         'umis_sim.closed_loop', 'umis_sim.fidelity', 'umis_sim.foxglove_bridge',
         'umis_sim.recorder', 'umis_sim.recording_session', 'umis_sim.replay', 'umis_msgs_py.names',
         'umis_msgs_py.isolation', 'umis_msgs_py.liveness', 'umis_msgs_py.bag', 'umis_msgs_py.bag.reader',
         'umis_msgs_py.bag.writer', 'umis_msgs_py.bag.recover', 'umis_msgs_py.message_types',
         'umis_control.trajectory.stream', 'umis_control.trajectory.goal_request',
         'umis_sim.plant_loop', 'umis_sim.board_bus',
         'umis_control.control.controller_setup', 'umis_msgs_py.parameters']
ROS = ['rclpy', 'sensor_msgs', 'std_msgs', 'diagnostic_msgs', 'geometry_msgs', 'trajectory_msgs',
       'rosgraph_msgs', 'builtin_interfaces', 'std_srvs', 'rcl_interfaces']


def test_the_cores_import_without_ros():
    code = ('import sys\n'
            f'for m in {ROS!r}:\n    sys.modules[m] = None     # any import of it fails\n'
            f'import importlib\nfor m in {CORES!r}:\n    importlib.import_module(m)\n'
            'print("ok")\n')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == 'ok', out.stderr[-2000:]
