"""The ENP arm's plant (seed 000): the URDF of its mechanism's tree.

The plant is the tree of the real mechanism (turret, upper arm, crank, coupler, forearm,
wrist), one revolute joint per motor plus the passive elbow alpha and the coupler's pivot,
the coupler's free end b pinned to the forearm (JOINT_POINT2POINT). pybullet cannot give
inverse dynamics of a closed chain, so forward dynamics are compared: the accelerations of
the constrained system under given motor torques against the model's ``forward_dynamics``.
"""
import hashlib
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from umis_control.model import ModelError, load_description, load_model
from umis_control.model.urdf import urdf_string
from umis_control.model.urdf_loop import loop_tree

ENP_PATH = Path(__file__).resolve().parents[1] / 'config' / 'enp.yaml'
L2, L3 = 0.4, 0.1                  # m: upper arm and coupler, crank (reference section 8)
ALPHA_STOP = math.radians(60.0)    # theta_m
STATES = 200


@pytest.fixture(scope='module')
def enp():
    return load_model(ENP_PATH)


def random_inside(enp, rng):
    """Actuated joints inside every stop: theta_2 and alpha drawn, theta_3 = theta_2 + alpha."""
    q = rng.uniform(enp.lower_limits, enp.upper_limits)
    q[2] = q[1] + rng.uniform(-ALPHA_STOP, ALPHA_STOP)
    return q


# --- the URDF ------------------------------------------------------------------------------

def test_umis_urdf_is_byte_for_byte_what_it_was():
    """The serial generator is untouched (sha256 of its output before the loop URDF came)."""
    d = load_description()
    assert hashlib.sha256(urdf_string(d).encode()).hexdigest() == \
        'a917909442503af06f2b00696079985b39991ae542afe4263d1f02d3ce7eeeb7'
    assert hashlib.sha256(urdf_string(d, 2.0).encode()).hexdigest() == \
        'e40b413b98f6b04a8c55894d5db3051a7eca5414a56c74d73acc12cd76ae583a'


def test_enp_urdf_is_the_mechanisms_tree(enp):
    tree = loop_tree(enp.description)
    assert urdf_string(enp.description) == tree.urdf
    root = ET.fromstring(tree.urdf)
    moving = [j.get('name') for j in root.iter('joint') if j.get('type') == 'continuous']
    # one joint per motor (motor 3 turns the crank) and two passive ones: the loop's
    # four pivots O (twice: upper arm and crank), c, a; the fourth, b, is the pin
    assert sorted(moving) == sorted(enp.joint_names + ['alpha', 'coupler_joint'])
    assert tree.motor_joint_names == enp.joint_names
    by_name = {j.name: j for j in tree.joints}
    assert by_name['joint_3'].coefficients.tolist() == [0, 0, 1, 0, 0, 0]      # the crank
    assert by_name['alpha'].coefficients.tolist() == [0, -1, 1, 0, 0, 0]       # elbow, passive
    assert by_name['coupler_joint'].coefficients.tolist() == [0, 1, -1, 0, 0, 0]
    assert by_name['alpha'].motor == by_name['coupler_joint'].motor == -1
    parents = {j.find('child').get('link'): j.find('parent').get('link')
               for j in root.iter('joint')}

    def carrier(link):                 # the moving link a frame is fixed to
        while parents[link].startswith('axis_') is False and parents[link] != 'base_link':
            link = parents[link]
        return parents[link]
    assert carrier('coupler') == 'axis_coupler_joint'
    assert parents['axis_coupler_joint'] == 'coupler_step_1'           # off the crank's frame
    assert carrier('coupler_step_1') == 'axis_joint_3'
    (closure,) = tree.closures
    # the secondary chain (2.8): b is L2 along the coupler from a, L3 along y_c from c
    assert (closure.parent_link, closure.child_link) == ('coupler', 'forearm')
    assert closure.point_in_parent == pytest.approx([L2, 0.0, 0.0], abs=1e-15)
    assert closure.point_in_child == pytest.approx([0.0, L3, 0.0], abs=1e-15)
    links = {l.get('name'): l for l in root.iter('link')}
    for body in enp.description.links + enp.description.loop_bodies:
        inertial = links[body.name].find('inertial')
        assert float(inertial.find('mass').get('value')) == body.mass
        assert float(inertial.find('inertia').get('ixx')) == body.inertia[0][0]


def test_the_loop_closes_on_the_closed_loops_angles(enp, rng):
    tree = loop_tree(enp.description)
    for _ in range(20):
        q = rng.uniform(-math.pi, math.pi, 6)
        assert tree.closure_gaps(tree.coupling @ q).max() < 1e-15
        opened = tree.coupling @ q
        opened[[j.name for j in tree.joints].index('alpha')] += 1e-3
        assert tree.closure_gaps(opened).max() == pytest.approx(L3 * 1e-3, rel=1e-6)


def test_a_coupling_without_loop_bodies_is_still_refused(enp):
    import dataclasses
    serial_equivalent = dataclasses.replace(enp.description, loop_bodies=())
    with pytest.raises(ModelError, match='without loop bodies'):
        urdf_string(serial_equivalent)
