"""The compiled bank of boards (umis_sim.board_core) against the scalar boards it replaces in the
in-process loop (umis_sim.board, umis_sim.board_cycle): bit for bit, on random samples and
commands over many cycles, with rejected commands, silences long enough to trip the watchdog,
injected faults and resets, lagging boards, ideal sensing and drives with a current loop."""
import math

import numpy as np
import pytest

from umis_sim.board import BoardConfig, BoardState, JointBoard
from umis_sim.board_core import BoardBank, BoardBankCycle
from umis_sim.board_cycle import BoardCycle

P = 5
T = 0.0005
CYCLE = P * T


def same(a, b) -> bool:
    """Bit for bit (the sign of a zero counts)."""
    return np.asarray(a, dtype=float).tobytes() == np.asarray(b, dtype=float).tobytes()


def random_configs(rng, n=6, **fixed):
    configs = []
    for a in range(n):
        limit = float(rng.uniform(5, 400))
        settings = dict(
            joint_name=f'joint_{a + 1}', effort_limit=limit, reject_above=2 * limit,
            counts_per_rev=int(rng.choice([4096, 131072, 1 << 20])),
            has_brake=bool(rng.integers(2)), servo_period=T, periods_per_cycle=P,
            watchdog_timeout=float(rng.choice([0.004, 0.0075, 0.010])),
            phase_offset=int(rng.integers(P)), ideal_sensing=bool(rng.random() < 0.2),
            torque_factor=float(rng.choice([1.0, 0.85, 1.2])),
            current_loop_bandwidth=float(rng.choice([0.0, 0.0, 250.0, 800.0])))
        settings.update(fixed)
        configs.append(BoardConfig(**settings))
    return configs


def samples(rng, q, configs):
    """One cycle of samples (P, n) from a random walk, some exactly on half a count and some at
    tiny negative angles (round(-0.3) * res is 0.0: no negative zero)."""
    pos = q + np.cumsum(rng.normal(0, 2e-4, (P, len(q))), axis=0)
    res = np.array([c.resolution for c in configs])
    half = rng.random((P, len(q))) < 0.05
    pos[half] = (np.round(pos / res)[half] + 0.5) * np.broadcast_to(res, pos.shape)[half]
    tiny = rng.random((P, len(q))) < 0.05
    pos[tiny] = -0.3 * np.broadcast_to(res, pos.shape)[tiny]
    return pos, rng.normal(0, 0.5, (P, len(q)))


def check_state(bank, boards):
    for a, b in enumerate(boards):
        assert bank.state(a) is b.state, a
        assert bank.fault_reason[a] == b.fault_reason, a
        assert bank.rejected_commands[a] == b.rejected_commands, a
        assert bank.last_rejection[a] == b.last_rejection, a
        assert bank.stale_cycles(a) == b.stale_cycles, a
        assert same(bank.max_command_age(a), b.max_command_age), a


@pytest.mark.parametrize('seed', range(6))
def test_the_bank_is_the_scalar_boards_bit_for_bit(seed):
    rng = np.random.default_rng(seed)
    configs = random_configs(rng)
    boards = [JointBoard(c) for c in configs]
    bank = BoardBank(configs)
    n = len(configs)
    q = rng.uniform(-2, 2, n)
    trips = rejections = 0
    for k in range(600):
        t = k * CYCLE
        pos, vel = samples(rng, q, configs)
        q = pos[-1]
        bank_pos, bank_vel = bank.process_samples(pos, vel)
        for a, b in enumerate(boards):
            r = b.process_samples(pos[:, a].tolist(), vel[:, a].tolist())
            assert same(bank_pos[a], r.position) and same(bank_vel[a], r.velocity), (k, a)
            assert bank.report(a) == r
        # the commands of this cycle: valid, silent (long enough to trip), not finite, too large
        values = rng.uniform(-1.5, 1.5, n) * np.array([c.effort_limit for c in configs])
        kind = rng.random(n)
        values[kind < 0.03] = np.nan
        values[(kind >= 0.03) & (kind < 0.06)] = np.inf
        big = (kind >= 0.06) & (kind < 0.1)
        values[big] = 3.0 * np.array([c.effort_limit for c in configs])[big]
        sent = rng.random(n) < (0.2 if (k // 40) % 3 == 2 else 0.97)     # bursts of silence
        latched = bank.command(values, t, sent)
        for a, b in enumerate(boards):
            if sent[a]:
                assert latched[a] == b.command(float(values[a]), t), (k, a)
            else:
                assert not latched[a]
        rejections += int((sent & ~np.isfinite(values)).sum())
        for a, b in enumerate(boards):                 # the operator's services, now and then
            if rng.random() < 0.004:
                bank.inject_fault(a, f'{b.config.joint_name}: injected')
                b.inject_fault(f'{b.config.joint_name}: injected')
            if rng.random() < 0.03:
                assert bank.reset(a) == b.reset()
        efforts, brakes = bank.efforts_for_next_cycle(t)
        for a, b in enumerate(boards):
            out = b.efforts_for_next_cycle(t)
            assert same(efforts[:, a], out.efforts), (k, a)
            assert bool(brakes[a]) == out.brake[-1], (k, a)
        trips += sum('watchdog' in b.fault_reason for b in boards)
        check_state(bank, boards)
    assert trips and rejections            # the paths were taken


def test_the_bank_cycle_is_six_board_cycles_of_the_in_process_loop(rng):
    """The lockstep handshake as the loop runs it (a command answers each report, some invalid,
    some sent twice): the same reports, drives, refusals and faults as six BoardCycles."""
    configs = random_configs(rng)
    cycles = [BoardCycle(JointBoard(c), a + 1, wait_for_controller=True)
              for a, c in enumerate(configs)]
    bus = BoardBankCycle(BoardBank(configs))
    n = len(configs)
    q = rng.uniform(-2, 2, n)
    pending_seen = 0
    for k in range(800):
        t = k * CYCLE
        pos, vel = samples(rng, q, configs)
        q = pos[-1]
        frames = [bc.frame(k, t, pos[:, a].tolist(), vel[:, a].tolist()) for a, bc in enumerate(cycles)]
        bank_pos, bank_vel = bus.frame(k, t, pos, vel)
        for a, (report, _, _) in enumerate(frames):
            assert same(bank_pos[a], report.position) and same(bank_vel[a], report.velocity)
        drives = [d for _, d, _ in frames]
        pending_seen += sum(d is None for d in drives[1:]) if k else 0
        values = rng.uniform(-1.2, 1.2, n) * np.array([c.effort_limit for c in configs])
        if (k // 50) % 4 == 3:                    # a run of invalid commands: the watchdog trips
            values[rng.random(n) < 0.9] = np.nan
        else:
            values[rng.random(n) < 0.05] = 10 * configs[0].reject_above
        for _ in range(2 if rng.random() < 0.05 else 1):    # a command sent twice
            for a, bc in enumerate(cycles):
                released = bc.command(t, float(values[a]))
                if drives[a] is None:
                    drives[a] = released
            bus.command(t, values)
        efforts, brakes = bus.drive()
        for a, bc in enumerate(cycles):
            assert drives[a] is not None and drives[a].cycle == k
            assert same(efforts[:, a], drives[a].efforts), (k, a)
            assert (brakes[:, a] == drives[a].brake).all(), (k, a)
        reasons = [r for bc in cycles for r in bc.rejections]
        assert sorted(bus.rejections) == sorted(reasons)
        bus.rejections.clear()
        for bc in cycles:
            bc.rejections.clear()
        check_state(bus.bank, [bc.board for bc in cycles])
        if k > 300 and all(bc.board.state is BoardState.FAULT for bc in cycles):
            break
    assert pending_seen and any('watchdog' in bc.board.fault_reason for bc in cycles)


def test_the_bank_refuses_boards_of_different_cycles_and_bad_frames():
    rng = np.random.default_rng(1)
    configs = random_configs(rng, 2)
    with pytest.raises(ValueError, match='periods_per_cycle'):
        BoardBank([configs[0], BoardConfig(**{**configs[1].__dict__, 'periods_per_cycle': 4,
                                              'phase_offset': 0})])
    bus = BoardBankCycle(BoardBank(configs))
    with pytest.raises(ValueError, match='expected frame 0'):
        bus.frame(1, CYCLE, np.zeros((P, 2)), np.zeros((P, 2)))
    bad = np.zeros((P, 2))
    bad[2, 1] = math.nan
    with pytest.raises(ValueError, match='not finite'):
        bus.frame(0, 0.0, bad, np.zeros((P, 2)))
    bus.frame(0, 0.0, np.zeros((P, 2)), np.zeros((P, 2)))     # nothing was taken from the bad one
    with pytest.raises(RuntimeError, match='wait for their command'):
        bus.drive()
    with pytest.raises(ValueError, match='answers no report'):
        bus.command(0.5, np.zeros(2))
