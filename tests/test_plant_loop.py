"""The plant's loop (umis_sim.plant_loop) without ROS: scripted peers and a fake wall clock.
The cases the live graph used to cover alone: a board that leaves mid-cycle, a frame lost
before discovery (sent again), the recorder behind and gone, every board gone and back,
real-time lateness."""
from types import SimpleNamespace

import numpy as np
import pytest

from umis_msgs_py.parameters import ParameterError
from umis_sim.plant_loop import PLANT_PARAMETERS, RESEND_PERIOD, PlantLoop, plant_options


class FakePlant:
    dof = 2
    options = SimpleNamespace(time_step=0.0005)
    description = SimpleNamespace(joints=[SimpleNamespace(limits=SimpleNamespace(effort=100.0))] * 2)

    def __init__(self):
        self.time, self.q, self.steps = 0.0, np.zeros(2), []

    def read(self):
        return SimpleNamespace(positions=self.q.copy(), velocities=np.zeros(2))

    def step(self, efforts, brakes):
        self.steps.append((np.array(efforts), np.array(brakes)))
        self.time += self.options.time_step
        self.q = self.q + 1e-3 * np.asarray(efforts)
        return SimpleNamespace(positions=self.q.copy(), velocities=np.zeros(2), efforts=np.array(efforts))

    def step_cycle(self, efforts, brakes):
        rows = [self.step(e, b) for e, b in zip(efforts, brakes)]
        return tuple(np.array([getattr(r, k) for r in rows]) for k in ('positions', 'velocities', 'efforts'))


class Ports:
    """The graph, scripted: ``on_spin(ports)`` runs at every spin (the peers' callbacks)."""

    def __init__(self, on_spin=None, cycles=None):
        self.now, self.frames, self.resent, self.diags, self.logs = 0.0, [], 0, [], []
        self.alive = {1: True, 2: True}
        self.recorder = True
        self.on_spin = on_spin or (lambda p: None)
        self.cycles = cycles
        self.loop = None

    def clock(self):
        return self.now

    def ok(self):
        return self.cycles is None or self.loop.cycle < self.cycles

    def spin(self, seconds):
        self.now += max(seconds, 1e-3)
        self.on_spin(self)

    def graph_ready(self):
        return True

    def board_alive(self, axis):
        return self.alive[axis]

    def recorder_alive(self):
        return self.recorder

    def publish_frame(self, cycle, t_ns, samples):
        self.frames.append((cycle, t_ns))

    def resend_frame(self):
        self.resent += 1

    def diagnostics(self, level, message, **values):
        self.diags.append((level, message, values))

    def log(self, level, text):
        self.logs.append((level, text))


def _loop(ports, **kw):
    loop = PlantLoop(FakePlant(), ports, periods_per_cycle=2, startup_settle=0.0,
                     clock=ports.clock, **kw)
    ports.loop = loop
    return loop


def _boards_answer(axes=(1, 2), effort=1.0):
    def on_spin(p):
        k = p.frames[-1][0] if p.frames else None
        for a in axes:
            if k is not None and p.alive[a]:
                p.loop.take_drive(a, k, [0.0, effort, effort])
    return on_spin


def test_each_cycle_waits_for_every_board_then_integrates():
    ports = Ports(_boards_answer(), cycles=5)
    loop = _loop(ports)
    loop.run()
    assert [f[0] for f in ports.frames] == [0, 1, 2, 3, 4]
    assert [f[1] for f in ports.frames] == [0, 1_000_000, 2_000_000, 3_000_000, 4_000_000]
    assert len(loop.plant.steps) == 10 and ports.resent == 0


def test_a_slow_board_is_waited_for_and_its_frame_sent_again():
    answered = {}

    def on_spin(p):
        k = p.frames[-1][0]
        p.loop.take_drive(1, k, [0.0, 1.0, 1.0])
        if p.now > 2.0 and k not in answered:          # board 2 answers after 2 s of wall time
            answered[k] = p.now
            p.loop.take_drive(2, k, [0.0, 2.0, 2.0])
    ports = Ports(on_spin, cycles=2)
    loop = _loop(ports)
    loop.run()
    assert not loop.collector.lost                       # slow is not dead: alive all along
    assert ports.resent >= int(2.0 / RESEND_PERIOD) - 1
    assert np.array_equal(loop.plant.steps[0][0], [1.0, 2.0])


def test_a_board_that_leaves_is_named_braked_and_time_goes_on():
    def on_spin(p):
        if p.loop.cycle == 2:
            p.alive[2] = False
        _boards_answer()(p)
    ports = Ports(on_spin, cycles=4)
    loop = _loop(ports)
    loop.run()
    assert loop.collector.lost == {2: (2, 'left the graph')}
    errors = [t for lvl, t in ports.logs if lvl == 'error']
    assert any('cycle 2' in t and 'joint_board_2 left the graph' in t for t in errors)
    assert ('error', 'joint_board_2 lost: left the graph') == ports.diags[0][:2]
    efforts, brakes = loop.plant.steps[-1]
    assert brakes[1] and not brakes[0]                 # the lost joint braked, the other driven
    assert loop.lost_boards() == '2'


def test_every_board_gone_stops_time_until_one_comes_back():
    def on_spin(p):
        if p.loop.cycle == 1 and p.now < 5.0:
            p.alive = {1: False, 2: False}
        elif p.now >= 5.0:
            p.alive = {1: True, 2: True}
        _boards_answer()(p)
    ports = Ports(on_spin, cycles=3)
    loop = _loop(ports)
    loop.run()
    assert loop.cycle == 3 and not loop.collector.lost
    assert any('every joint board has left the graph' in t for _, t in ports.logs)
    assert any(m == 'stopped: every joint board lost' for _, m, _ in ports.diags)
    assert any('back on the graph' in t for _, t in ports.logs)


def test_lockstep_waits_for_the_recorder_then_goes_on_without_it_once_gone():
    def on_spin(p):
        _boards_answer()(p)
        if p.loop.cycle < 3:
            p.loop.take_recorder_progress(p.loop.cycle * p.loop.cycle_period_ns)
        elif p.now > 10.0:
            p.recorder = False                        # stalls at cycle 3, then leaves
    ports = Ports(on_spin, cycles=8)
    loop = _loop(ports, recorder_lag=1)
    loop.run()
    assert loop.recorder_gone and loop.cycle == 8
    assert ports.now > 10.0                           # it waited while the recorder was alive
    assert ('error', 'recorder lost: left the graph') == ports.diags[0][:2]


def test_malformed_drives_are_refused_with_the_reason():
    loop = _loop(Ports())
    assert 'expected 3 finite values, got 2' in loop.take_drive(1, 0, [0.0, 1.0])
    assert 'finite' in loop.take_drive(1, 0, [0.0, np.nan, 1.0])
    assert 'expected 6 finite values' in loop.take_bus_drive(0, [0.0] * 5)
    assert "beyond the joint's limit 100 N*m" in loop.take_drive(2, 0, [0.0, 1e6, 1.0])
    assert 'brake 0.5: expected 0 or 1' in loop.take_drive(2, 0, [0.5, 1.0, 1.0])
    assert 'cycle 7: the plant is at cycle 0' in loop.take_drive(2, 7, [0.0, 1.0, 1.0])
    assert 'axis 2: a torque of 1e+06' in loop.take_bus_drive(0, [0.0, 1.0, 1.0, 0.0, 1e6, 1.0])
    assert loop.refused_drives == 7
    assert loop.collector.missing(0) == [1, 2]        # nothing taken, not even axis 1 of the bus
    assert loop.take_bus_drive(0, [0.0, 1.0, 1.0, 1.0, 2.0, 2.0]) == ''
    assert loop.collector.missing(0) == []


def test_real_time_counts_late_cycles():
    def on_spin(p):
        if p.loop.cycle == 2:
            p.now += 0.1                               # one slow moment: 40 periods late
    ports = Ports(on_spin)
    loop = _loop(ports, mode='realtime', duration=6 * 0.001)      # 6 cycles of 2 periods
    loop.run()
    assert loop.late_cycles >= 1 and loop.worst_lateness > 0.09
    loop.finish()
    assert ports.diags[-1][:2] == ('ok', 'finished')
    assert ports.diags[-1][2]['late_cycles'] == loop.late_cycles and ports.frames[-1][0] == 6


def test_a_stop_publishes_no_frame_after_the_last_cycle_began():
    """Ctrl-C ends the loop wherever it is; the node then calls finish(): after a stop (not a
    normal end) it publishes nothing, so no instant is ever published twice."""
    ports = Ports(_boards_answer(), cycles=4)
    loop = _loop(ports)
    loop.run()
    published = list(ports.frames)
    loop.finish()
    assert ports.frames == published and [f[0] for f in published] == [0, 1, 2, 3]
    assert not any(d[1] == 'finished' for d in ports.diags)


def test_the_frame_of_an_instant_is_always_its_own_state():
    """The cycle index and its samples change in one assignment (a stop between the two can
    never publish one instant's state under another's stamp)."""
    ports = Ports(_boards_answer(), cycles=3)
    loop = _loop(ports)
    loop.run()
    cycle, samples = loop.frame_state
    assert cycle == loop.cycle == 3 and samples is loop.samples
    assert np.array_equal(samples[0][-1], loop.plant.q)       # the state reached at t_3


def test_parameters_and_options():
    p = PLANT_PARAMETERS.validate({'initial_positions': [0.1, 0.2], 'payload_mass': 2.0})
    o = plant_options(p)
    assert o.initial_positions == (0.1, 0.2) and o.initial_velocities is None and o.payload_mass == 2.0
    with pytest.raises(ParameterError, match='parameter mode'):
        PLANT_PARAMETERS.validate({'mode': 'fast'})
    with pytest.raises(ParameterError, match='parameter payload_mass: must be >= 0.0'):
        PLANT_PARAMETERS.validate({'payload_mass': -1.0})


def test_real_time_slips_after_a_late_cycle_instead_of_bursting_the_missed_frames():
    """A cycle more than a period late (the plant held up 100 ms): sim time falls behind the
    wall clock by that much, said in the figures, and the next frames keep their period.
    Sending the 100 missed frames back to back made commands answered in time look several
    cycles old in sim time (a boards' watchdog tripped after a 4 ms late cycle)."""
    class Timed(Ports):
        slowed = False

        def spin(self, seconds):
            self.now += max(seconds, 1e-6)
            self.on_spin(self)

        def publish_frame(self, cycle, t_ns, samples):
            self.frames.append((cycle, t_ns, self.now))

    def on_spin(p):
        if p.loop.cycle == 2 and not p.slowed:
            p.slowed, p.now = True, p.now + 0.1          # one slow moment: 100 periods late
    ports = Timed(on_spin)
    loop = _loop(ports, mode='realtime', duration=12 * 0.001)     # 12 cycles of 1 ms
    loop.run()
    walls = [f[2] for f in ports.frames]
    gaps = np.diff(walls[3:])                            # the frames after the slow one
    assert len(gaps) >= 6 and gaps.min() > 0.9e-3, gaps
    assert loop.late_cycles == 1 and 0.099 < loop.slipped < 0.101
    assert loop.figures()['slipped_ms'] == round(loop.slipped * 1e3, 3)
