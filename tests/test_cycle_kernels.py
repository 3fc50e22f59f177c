"""The controller cycle's compiled kernels against the numpy code they replace (the reference).

Every comparison is bit for bit (``tobytes``): lockstep runs must stay bit-identical, so the
kernels repeat the reference's floating-point operations in its order. Random inputs, and the
fault paths: saturation and anti-windup, integral clamping, encoder glitches and a failing
encoder, real time skipping instants, path and tool tolerances, refused reference samples, a
board in fault, every board's report refused.
"""
import numpy as np
import pytest

from umis_control.control import ReferenceSample, Supervisor, build_law
from umis_control.control.cycle import ControllerCycle
from umis_control.control.plausibility import EncoderCheck
from umis_control.control.supervisor import Tolerances
from umis_control.control.tool_point import ToolPoint
from umis_control.model import gravity_torque, load_description, tool_pose

PERIOD = 0.0025
LAWS = ('computed_torque', 'computed_torque_pid', 'independent_pid')


def same(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


@pytest.mark.parametrize('law', LAWS)
@pytest.mark.parametrize('friction', ('none', 'coulomb', 'full'))
@pytest.mark.parametrize('velocity', ('desired', 'measured'))
def test_compiled_law_equals_its_numpy_reference(model, rng, law, friction, velocity):
    fast = build_law(model, law, 'hand_tuned', PERIOD, friction, velocity, q_start=np.full(6, 0.3))
    ref = build_law(model, law, 'hand_tuned', PERIOD, friction, velocity, q_start=np.full(6, 0.3))
    ref.compiled = False
    assert fast.compiled
    if law == 'independent_pid':               # a preloaded integral (bumpless start)
        for x in (fast, ref):
            x.preload(gravity_torque(model, np.full(6, 0.3)))
    saturated = clamped = 0
    for k in range(800):
        scale = 10.0 ** rng.integers(-4, 2)    # small errors to saturating ones
        args = [rng.normal(size=6) * scale for _ in range(5)]
        if k % 5 == 0:                         # zero and signed-zero velocities (friction's sign)
            args[1][rng.integers(6)] = 0.0
            args[3][rng.integers(6)] = -0.0
        if k % 200 == 0:
            for x in (fast, ref):
                x.reset()
        a, b = fast.torque(*args), ref.torque(*args)
        assert same(a, b), (k, a, b)
        assert same(fast.integral, ref.integral) and same(fast.saturated, ref.saturated)
        saturated += int(fast.saturated.any())
        clamped += int(np.any(np.isfinite(fast.integral_limit)) and fast.gains.ki.any()
                       and np.any(np.abs(fast.integral * fast.gains.ki) >= fast.integral_limit * 0.999))
    assert saturated > 50                     # the saturation and anti-windup paths ran
    # inputs the kernel does not take as they are (integer arrays) go to the reference
    q, z = np.array([0, 1, 0, 0, 1, 0]), np.zeros(6)
    assert same(fast.torque(q, z, q + 1, z, z), ref.torque(q, z, q + 1, z, z))


def test_compiled_encoder_filter_equals_its_numpy_reference(model, rng):
    d = load_description()
    resolution = [2 * np.pi / j.drive.encoder_counts_per_rev for j in d.joints]
    fast = EncoderCheck(model.velocity_limits, PERIOD, resolution)
    ref = EncoderCheck(model.velocity_limits, PERIOD, resolution)
    ref.compiled = False
    q = rng.uniform(model.lower_limits, model.upper_limits)
    seen_failing = 0
    for k in range(3000):
        q = q + rng.normal(size=6) * 1e-3
        qd = rng.normal(size=6)
        if k % 13 == 0:                        # a glitch: a step no arm makes in one cycle
            q = q.copy()
            q[rng.integers(6)] += rng.choice([-1, 1]) * 0.3
        if k % 17 == 0:
            qd[rng.integers(6)] = 1e3          # a velocity estimate beyond the limit
        if 500 <= k < 506:
            q = q + 0.5 * (k % 2)              # a failing encoder: implausible cycles in a row
        dt = None if k % 3 else PERIOD * rng.integers(1, 5)     # real time may skip instants
        a, b = fast.filter(q, qd, dt), ref.filter(q, qd, dt)
        assert same(a[0], b[0]) and same(a[1], b[1]) and a[2] == b[2], k
        assert same(fast.run, ref.run) and same(fast.rejected, ref.rejected)
        assert fast.failing() == ref.failing()
        seen_failing += bool(fast.failing())
    assert seen_failing and fast.rejected.sum() > 200


def test_tool_point_equals_tool_pose(model, rng):
    tool = ToolPoint(model)
    assert tool.compiled
    for _ in range(500):
        q = rng.uniform(model.lower_limits, model.upper_limits)
        assert same(tool(q), tool_pose(model, q)[:3, 3])
        assert same(tool.pose(q), tool_pose(model, q))


def _tolerances(model, rng):
    d = load_description()
    t = Tolerances.from_settings(d.control)
    yield t
    yield Tolerances(path=np.full(6, 1e-3), goal=t.goal, goal_time=t.goal_time, tool=1e-3, hold=t.hold)
    path = np.full(6, 1e-3)
    path[2] = 0.0                              # a zero tolerance: 0/0 is NaN, x/0 is inf
    yield Tolerances(path=path, tool=0.0)
    yield Tolerances()


def test_compiled_path_check_equals_its_numpy_reference(model, rng):
    tool = ToolPoint(model)
    for tol in _tolerances(model, rng):
        for tool_position in (tool, None):
            law = build_law(model, 'computed_torque', 'hand_tuned', PERIOD)
            fast = Supervisor(law, tolerances=tol, tool_position=tool_position)
            ref = Supervisor(law, tolerances=tol, tool_position=tool_position, compiled=False)
            assert fast.compiled and not ref.compiled
            texts = 0
            for x in (fast, ref):
                x.move_max_error = np.zeros(6)
                x.move_max_tool = 0.0 if tool_position is not None else np.nan
            for k in range(400):
                q = rng.uniform(model.lower_limits, model.upper_limits)
                q_d = q + rng.normal(size=6) * 10.0 ** rng.integers(-6, 1)
                if k % 11 == 0:
                    q_d[2] = q[2]                  # no error on the zero-tolerance axis
                with np.errstate(divide='ignore', invalid='ignore'):    # the reference's x/0
                    a, b = fast._path_violation(q, q_d), ref._path_violation(q, q_d)
                assert a == b, (k, a, b)
                assert same(fast.move_max_error, ref.move_max_error)
                assert same(fast.move_max_tool, ref.move_max_tool)
                texts += bool(a)
            assert texts > 0 or (tol.path is None and not tol.tool)


def _sample(t, q, qd, qdd, end, move='m'):
    return ReferenceSample(t, np.asarray(q, dtype=float), np.asarray(qd, dtype=float),
                           np.asarray(qdd, dtype=float), end, move)


@pytest.mark.parametrize('lockstep', (True, False))
def test_compiled_reference_test_equals_its_numpy_reference(model, rng, lockstep):
    d = load_description()

    def core(compiled):
        c = ControllerCycle(model, lambda q0: build_law(model, 'computed_torque', 'hand_tuned',
                                                        PERIOD), period=PERIOD,
                            max_data_age=d.control.max_data_age, lockstep=lockstep,
                            compiled=compiled)
        c.supervisor = Supervisor(build_law(model, 'computed_torque', 'hand_tuned', PERIOD))
        return c
    fast, ref = core(True), core(False)
    lo, hi, v = model.lower_limits, model.upper_limits, model.velocity_limits
    problems = 0
    for k in range(3000):
        q = rng.uniform(lo - 0.02, hi + 0.02)          # some outside the stops
        qd = rng.uniform(-1.01, 1.01) * v              # some beyond the velocity limits
        qdd = rng.normal(size=6)
        if k % 50 == 0:
            (q if k % 100 else qdd)[rng.integers(6)] = np.nan
        t = k * PERIOD
        end = t + rng.choice([-1.0, 1.0, np.inf, np.nan]) if k % 40 == 0 else t + 1.0
        # a move id: its start instant in ns (real time allows for its skipped first instants)
        move = str(int(round((t - PERIOD * rng.integers(0, 60)) * 1e9))) if k % 7 else 'other'
        s = _sample(t, q, qd, qdd, end, move)
        hold = q + rng.normal(size=6) * 10.0 ** rng.integers(-4, 0)
        for c in (fast, ref):
            c.supervisor.hold_position = hold          # the origin of a move's first sample
        if k % 3 == 0:                                  # a previous sample of the move, near
            prev = _sample(t - PERIOD * rng.integers(0, 3), q + rng.normal(size=6) * 1e-3,
                           qd, qdd, t + 1.0, move)
            fast.last_reference = ref.last_reference = prev
        elif k % 3 == 1:
            fast.last_reference = ref.last_reference = None
        a, b = fast.reference_problem(s), ref.reference_problem(s)
        assert a == b, (k, a, b)
        problems += bool(a)
    assert 300 < problems < 2900


def _scenario(model, d, compiled, law, lockstep, rng_seed):
    """A move with noise, glitches, a failing encoder, a board fault, refused and missing
    samples, refused reports; every output of the cycle."""
    from umis_control.trajectory import plan_named_move
    move = d.move('reference')
    traj = _scenario.traj = getattr(_scenario, 'traj', None) or plan_named_move(
        model, move, move.start, PERIOD)
    rng = np.random.default_rng(rng_seed)
    core = ControllerCycle(
        model, lambda q0: build_law(model, law, 'hand_tuned', PERIOD, q_start=q0), period=PERIOD,
        max_data_age=d.control.max_data_age, lockstep=lockstep,
        tolerances=Tolerances.from_settings(d.control),
        encoder_resolution=[2 * np.pi / j.drive.encoder_counts_per_rev for j in d.joints],
        tool_position=ToolPoint(model), gravity=lambda q: gravity_torque(model, q),
        compiled=compiled)
    period_ns = int(round(PERIOD * 1e9))
    first = 40
    end_ns = first * period_ns + int(round(traj.duration * 1e9))
    outs = []
    q = np.array(traj.positions[0])
    for k in range(first + len(traj) + 200):
        if not lockstep and k % 9 == 4:
            continue                                   # real time: an instant skipped
        t_ns = k * period_ns
        i = k - first
        ref = None
        if 0 <= i < len(traj):
            ref = _sample(t_ns * 1e-9, traj.positions[i], traj.velocities[i],
                          traj.accelerations[i], end_ns * 1e-9, 'move')
            q = traj.positions[i]
        if k == first + 300:
            ref = _sample(t_ns * 1e-9, traj.positions[i] + 0.5, traj.velocities[i],
                          traj.accelerations[i], end_ns * 1e-9, 'move')   # a jump: refused
        if k == first + 320:
            core.set_board_fault(3, 'overcurrent')
        if k == first + 330:
            core.set_board_fault(3, None)
        if ref is not None and k % 97 == 0:
            outs += core.refuse_reference(t_ns, 'malformed', 'move')
        else:
            outs += core.take_reference(t_ns, ref)
        q_m = q + rng.normal(size=6) * 5e-5
        qd_m = rng.normal(size=6) * 1e-2
        if k % 31 == 0:
            q_m[rng.integers(6)] += 0.2                # glitch
        if first + 350 <= k < first + 355:
            q_m[1] += 0.3 * (k % 2)                    # failing encoder: stops the move
        reports = [(a + 1, q_m[a], qd_m[a]) for a in range(6)]
        if k % 53 == 0:
            reports[2] = (3, np.nan, 0.0)              # refused report: the cycle waits / stale
        if k % 59 == 0:
            reports.append((7, 0.0, 0.0))              # unknown axis
        outs += core.take_reports(t_ns, reports)
    return outs, core.notes


@pytest.mark.parametrize('law', LAWS)
@pytest.mark.parametrize('lockstep', (True, False))
def test_compiled_cycle_equals_its_numpy_reference_on_a_faulty_run(model, law, lockstep):
    d = load_description()
    fast, fast_notes = _scenario(model, d, True, law, lockstep, 5)
    ref, ref_notes = _scenario(model, d, False, law, lockstep, 5)
    assert len(fast) == len(ref) > 1000
    assert fast_notes == ref_notes
    events = set()
    for a, b in zip(fast, ref):
        assert a.t_ns == b.t_ns and a.implausible == b.implausible and a.commanded == b.commanded
        assert same(a.q, b.q) and same(a.qd, b.qd)
        ra, rb = a.result, b.result
        for f in ('effort', 'q_desired', 'qd_desired', 'error', 'error_rate'):
            assert same(getattr(ra, f), getattr(rb, f)), (a.t_ns, f)
        assert (ra.mode, ra.event, ra.move_id, ra.event_kind, ra.event_reason) == \
               (rb.mode, rb.event, rb.move_id, rb.event_kind, rb.event_reason)
        if ra.event_kind is not None:
            events.add(str(ra.event_kind))
    assert {'started', 'stopped', 'recovered', 'aborted'} <= events, events
    assert any(o.implausible for o in fast)


@pytest.mark.parametrize('law', LAWS)
def test_compiled_tracked_cycle_equals_path_check_then_law(model, rng, law):
    """The fused call (path check, then the law only within tolerances) against the
    reference's two steps; violations leave the law's state untouched."""
    tool = ToolPoint(model)
    tol = Tolerances(path=np.full(6, 0.05), tool=0.02)
    sups = []
    for compiled in (True, False):
        x = Supervisor(build_law(model, law, 'hand_tuned', PERIOD, q_start=np.full(6, 0.3)),
                       tolerances=tol, tool_position=tool, compiled=compiled)
        x.move_max_error, x.move_max_tool = np.zeros(6), 0.0
        sups.append(x)
    fast, ref = sups
    assert fast._fused_law and fast.law.compiled and not ref.law.compiled
    violations = 0
    for k in range(1500):
        q = rng.uniform(model.lower_limits, model.upper_limits)
        q_d = q + rng.normal(size=6) * 10.0 ** rng.integers(-5, 0)
        qd, qd_d, qdd_d = (rng.normal(size=6) for _ in range(3))
        text, effort = fast._track(q, qd, q_d, qd_d, qdd_d)
        want_text = ref._path_violation(q, q_d)
        want = None if want_text else ref.law.torque(q, qd, q_d, qd_d, qdd_d)
        assert text == want_text, k
        assert (effort is None and want is None) or same(effort, want), k
        assert same(fast.move_max_error, ref.move_max_error)
        assert same(fast.move_max_tool, ref.move_max_tool)
        assert same(fast.law.integral, ref.law.integral) and same(fast.law.saturated, ref.law.saturated)
        violations += bool(text)
    assert 100 < violations < 1400
