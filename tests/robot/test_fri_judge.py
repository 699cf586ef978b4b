"""The judge a commanding client acts through: counters, stamps and FRI's session state machine."""

from __future__ import annotations

from dummyarm.robot.fri import fri_pb2
from dummyarm.robot.fri.judge import CONFIRM_MESSAGES, RESTART_MESSAGES, FriJudge

from tests.support.robot_helpers import valid_monitoring

PERIOD_NS = 10_000_000
T0_NS = 5_000_000_000  # the controller's clock at seq 0
HOST0_NS = 90_000_000_000  # the host's receive clock at seq 0 (a different epoch)


def message(seq, state=fri_pb2.COMMANDING_ACTIVE, quality=fri_pb2.EXCELLENT, stamp_ns=None):
    msg = fri_pb2.FRIMonitoringMessage.FromString(valid_monitoring(seq=seq, state=state))
    t = T0_NS + seq * PERIOD_NS if stamp_ns is None else stamp_ns
    msg.monitorData.timestamp.sec, msg.monitorData.timestamp.nanosec = divmod(t, 1_000_000_000)
    msg.connectionInfo.quality = quality
    msg.connectionInfo.sendPeriod = 10
    return msg


def arrival(seq, delay_ns=300_000):
    return HOST0_NS + seq * PERIOD_NS + delay_ns


def run_in(judge, first, last, **kw):
    return [judge.judge(message(s, **kw), arrival(s)) for s in range(first, last)]


def test_the_controllers_own_stream_is_accepted():
    judge = FriJudge()
    assert run_in(judge, 0, 200) == [None] * 200
    assert not judge.refused


def test_repeated_older_and_jumping_counters_are_refused():
    judge = FriJudge()
    run_in(judge, 0, 10)
    assert "does not advance" in judge.judge(message(9), arrival(10))
    assert "does not advance" in judge.judge(message(3), arrival(10))
    assert "jumps by" in judge.judge(message(10_000), arrival(10))
    assert judge.judge(message(10), arrival(10)) is None  # judged against the last accepted
    assert judge.refused["sequence"] == 3


def test_future_stamps_are_refused_and_do_not_move_the_reference():
    judge = FriJudge()
    run_in(judge, 0, 50)
    # 150 forged messages in order, each stamped 0.1 s on: none is believed
    verdicts = [
        judge.judge(message(50 + k, stamp_ns=T0_NS + 50 * PERIOD_NS + (k + 1) * 100_000_000), arrival(50 + k))
        for k in range(150)
    ]
    assert all(v is not None and "from the future" in v for v in verdicts)
    assert judge.refused["timestamp"] == 150
    assert judge.judge(message(200), arrival(200)) is None  # the real controller goes on


def test_commanding_active_to_monitoring_wait_from_an_odd_message_is_not_obeyed():
    judge = FriJudge()
    run_in(judge, 0, 20)
    # good quality, its stamp 0.3 periods after the last where the counter puts it one period on
    odd = message(20, state=fri_pb2.MONITORING_WAIT, stamp_ns=T0_NS + 19 * PERIOD_NS + 3_000_000)
    assert "is not a change" in judge.judge(odd, arrival(20))
    odd = message(20, state=fri_pb2.MONITORING_WAIT, stamp_ns=T0_NS + 20 * PERIOD_NS)
    assert "is not a change" in judge.judge(odd, arrival(20))  # in place, but at good quality
    assert judge.judge(message(21), arrival(21)) is None  # still COMMANDING_ACTIVE


def test_an_abort_in_place_is_believed_at_once_and_a_suspect_change_after_confirmation():
    judge = FriJudge()
    run_in(judge, 0, 20)
    assert judge.judge(message(20, state=fri_pb2.MONITORING_WAIT, quality=fri_pb2.POOR), arrival(20)) is None
    judge = FriJudge()
    run_in(judge, 0, 20)
    # at good quality the controller does not drop to MONITORING_WAIT: believed only once
    # CONFIRM_MESSAGES messages in order all say so
    verdicts = run_in(judge, 20, 20 + CONFIRM_MESSAGES, state=fri_pb2.MONITORING_WAIT)
    assert all(v is not None for v in verdicts[:-1]) and verdicts[-1] is None
    assert judge.refused["session_state"] == CONFIRM_MESSAGES - 1


def test_the_usual_transitions_pass():
    judge = FriJudge()
    seq = 0
    for state in (
        fri_pb2.MONITORING_WAIT,
        fri_pb2.MONITORING_READY,
        fri_pb2.COMMANDING_WAIT,
        fri_pb2.COMMANDING_ACTIVE,
        fri_pb2.MONITORING_READY,
        fri_pb2.IDLE,
    ):
        for _ in range(3):
            assert judge.judge(message(seq, state=state), arrival(seq)) is None
            seq += 1


def test_a_restarted_controller_is_taken_after_a_run_in_order():
    judge = FriJudge()
    run_in(judge, 1000, 1100)
    # counter and clock from zero again, arriving later
    verdicts = [judge.judge(message(s), arrival(1100 + s)) for s in range(RESTART_MESSAGES + 5)]
    assert all(v is not None for v in verdicts[: RESTART_MESSAGES - 1])
    assert verdicts[RESTART_MESSAGES - 1 :] == [None] * 6
