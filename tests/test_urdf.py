"""The generated URDF: structure, limits, inertias, and that pybullet reads what we wrote."""
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from umis_control.model.urdf import urdf_string, write_urdf


def test_urdf_structure_and_limits(model):
    root = ET.fromstring(urdf_string(model.description))
    joints = {j.get('name'): j for j in root.iter('joint')}
    revolute = [j for j in root.iter('joint') if j.get('type') == 'revolute']
    assert [j.get('name') for j in revolute] == model.joint_names
    for j, desc in zip(revolute, model.description.joints):
        limit = j.find('limit')
        assert float(limit.get('lower')) == pytest.approx(desc.limits.dh_min)
        assert float(limit.get('upper')) == pytest.approx(desc.limits.dh_max)
        assert float(limit.get('effort')) == desc.limits.effort
        assert float(limit.get('velocity')) == desc.limits.velocity
    links = {l.get('name'): l for l in root.iter('link')}
    for desc in model.description.links:
        inertial = links[desc.name].find('inertial')
        assert float(inertial.find('mass').get('value')) == desc.mass
        I = inertial.find('inertia')
        assert float(I.get('ixy')) == desc.inertia[0][1]
        assert float(I.get('izz')) == desc.inertia[2][2]
    # every link has an explicit inertial except the fixed root (KDL refuses a root inertia)
    assert all(l.find('inertial') is not None for n, l in links.items() if n != 'base_link')
    assert 'tool_fixed' in joints


def test_pybullet_reads_masses_and_inertias(model, bullet):
    import pybullet
    client, body = bullet
    names = {pybullet.getJointInfo(body, i, physicsClientId=client)[12].decode(): i
             for i in range(pybullet.getNumJoints(body, physicsClientId=client))}
    for desc in model.description.links:
        info = pybullet.getDynamicsInfo(body, names[desc.name], physicsClientId=client)
        assert info[0] == pytest.approx(desc.mass)
        principal = np.sort(np.linalg.eigvalsh(np.array(desc.inertia)))
        assert np.sort(info[2]) == pytest.approx(principal, rel=1e-6)
    for name in ['axis_1', 'axis_6', 'tool']:
        assert pybullet.getDynamicsInfo(body, names[name], physicsClientId=client)[0] == 0.0


def test_payload_mass_changes_gravity_torque(model, tmp_path):
    import pybullet
    client = pybullet.connect(pybullet.DIRECT)
    try:
        pybullet.setGravity(0, 0, -9.81, physicsClientId=client)
        q = [0.0, 0.5, 0.2, 0.0, 1.2, 0.0]
        torques = []
        for payload in (0.0, 10.0):
            path = write_urdf(model.description, tmp_path / f'p{payload}.urdf', payload)
            body = pybullet.loadURDF(str(path), useFixedBase=True,
                                     flags=pybullet.URDF_USE_INERTIA_FROM_FILE,
                                     physicsClientId=client)
            torques.append(np.array(pybullet.calculateInverseDynamics(
                body, q, [0.0] * 6, [0.0] * 6, physicsClientId=client)))
        # 10 kg at the tool point: joint 2's torque grows by m g times the horizontal lever arm
        from umis_control.model import tool_pose
        T = tool_pose(model, np.array(q))
        from umis_control.model import forward_kinematics
        o1 = forward_kinematics(model, np.array(q))[1]
        z1 = o1[:3, 2]
        arm = T[:3, 3] - o1[:3, 3]
        expected = np.dot(np.cross(arm, [0, 0, 10.0 * 9.81]), z1)
        assert torques[1][1] - torques[0][1] == pytest.approx(expected, rel=1e-9)
    finally:
        pybullet.disconnect(client)


def test_negative_payload_is_refused(model):
    with pytest.raises(ValueError, match='payload_mass'):
        urdf_string(model.description, -1.0)
