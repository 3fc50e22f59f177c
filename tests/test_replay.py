"""The replay's pacing core without ROS: what is due when, on a wall clock the test drives."""
import pytest

from umis_msgs_py.bag import Recording, RecordingWriter, qos
from umis_msgs_py.bag.schema import message_definition
from umis_sim.replay import ReplayPacer, ReplayPlan, Step, plan_replay

S = 1_000_000_000
BASE = 7 * S                   # the recording's first log time
T0 = 100.0                     # the wall time (s) the replay starts at


def _run(plan, log_times, *, clock=True, clock_rate=0.0, late=0.0):
    """[(wall seconds after the start, Step)] as a node following the pacer would publish
    them; ``late`` seconds are lost before each step (a slow publisher)."""
    pacer = plan.pacer(clock=clock, clock_rate=clock_rate)
    now = T0
    pacer.start(now)
    out = []
    for t in log_times:
        for step in pacer.steps(t):
            now += late
            now += pacer.wait(step.time_ns, now)
            out.append((round(now - T0, 9), step))
    return out


def _plan(rate, start_ns=BASE, end_ns=BASE + 10 * S):
    return ReplayPlan([], start_ns, end_ns, rate)


LOG = [BASE, BASE + S // 2, BASE + 2 * S]


def test_rate_one_publishes_at_the_recorded_offsets_with_a_clock_each():
    got = _run(_plan(1.0), LOG)
    assert got == [(0.0, Step(BASE, True, True)), (0.5, Step(BASE + S // 2, True, True)),
                   (2.0, Step(BASE + 2 * S, True, True))]


def test_rate_two_publishes_twice_as_fast():
    assert [w for w, _ in _run(_plan(2.0), LOG)] == [0.0, 0.25, 1.0]


def test_rate_zero_publishes_at_once_and_without_ticks():
    got = _run(_plan(0.0), LOG, clock_rate=100.0)
    assert [w for w, _ in got] == [0.0, 0.0, 0.0]
    assert all(s.message for _, s in got)


def test_a_start_offset_is_due_at_the_start():
    got = _run(_plan(1.0, start_ns=BASE + S), [BASE + S, BASE + 3 * S // 2])
    assert [w for w, _ in got] == [0.0, 0.5]


def test_clock_ticks_fill_the_gaps_and_a_repeated_time_gets_no_second_clock():
    got = _run(_plan(1.0), [BASE, BASE + 350_000_000, BASE + 350_000_000], clock_rate=10.0)
    assert [(w, s.clock, s.message) for w, s in got] == [
        (0.0, True, True), (0.1, True, False), (0.2, True, False), (0.3, True, False),
        (0.35, True, True), (0.35, False, True)]
    exact = _run(_plan(1.0), [BASE, BASE + 200_000_000], clock_rate=10.0)   # a tick would land on it
    assert [(w, s.clock, s.message) for w, s in exact] == [(0.0, True, True), (0.1, True, False),
                                                           (0.2, True, True)]
    no_clock = _run(_plan(1.0), [BASE, BASE + 350_000_000], clock=False, clock_rate=10.0)
    assert [(w, s.clock, s.message) for w, s in no_clock] == [(0.0, False, True), (0.35, False, True)]


def test_a_late_publisher_does_not_wait_and_does_not_catch_up_by_skipping():
    got = _run(_plan(1.0), LOG, late=1.0)       # 1 s lost before each message
    assert [w for w, _ in got] == [1.0, 2.0, 3.0]
    pacer = _plan(1.0).pacer()
    pacer.start(T0)
    assert pacer.wait(BASE + S, T0 + 5.0) == 0.0 and pacer.wait(BASE + S, T0) == 1.0
    assert pacer.due(BASE + 2 * S) == T0 + 2.0


def test_pacer_refuses_misuse():
    with pytest.raises(RuntimeError, match='call start'):
        ReplayPacer(_plan(1.0)).wait(BASE, T0)
    with pytest.raises(Exception, match='clock rate'):
        ReplayPacer(_plan(1.0), clock_rate=-1.0)


def test_an_empty_recording_gives_nothing_to_pace(tmp_path):
    path = tmp_path / 'empty.mcap'
    with RecordingWriter(str(path)) as w:
        w.add_channel('/s', 'std_msgs/msg/String', message_definition('std_msgs/msg/String'),
                      qos.dump_profiles([qos.profile(1, 10, 1, 2)]))
    with Recording(str(path)) as rec:
        plan = plan_replay(rec, rate=2.0)
        assert rec.message_count == 0
        log_times = [t for _, t, _, _ in rec.messages(['/s'], plan.start_ns, plan.end_ns + 1)]
    assert log_times == [] and _run(plan, log_times, clock_rate=100.0) == []


def test_replay_parameters_are_checked_once_naming_them():
    import pytest
    from umis_msgs_py.parameters import ParameterError
    from umis_sim.replay import REPLAY_PARAMETERS
    assert REPLAY_PARAMETERS.validate({'file': 'run.mcap'}).rate == 1.0
    for values, words in (({}, 'parameter file: a recording is needed'),
                          ({'file': 'a.mcap', 'rate': -1.0}, 'parameter rate: must be >= 0.0'),
                          ({'file': 'a.mcap', 'clock_rate': -5.0}, 'parameter clock_rate')):
        with pytest.raises(ParameterError, match=words):
            REPLAY_PARAMETERS.validate(values)
