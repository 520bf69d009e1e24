"""The ROS-free readers of recorded runs use MotionCommand's constants, value for value."""

from rfid_core import run_data
from rfid_interfaces.action import ApproachTag
from rfid_interfaces.msg import MotionCommand


def test_run_data_knows_every_mode_and_outcome_of_the_message():
    names = [n for n in dir(MotionCommand) if n.isupper() and not n.startswith('_')]
    consts = {n: getattr(MotionCommand, n) for n in names
              if isinstance(getattr(MotionCommand, n), int)}
    assert {'STOP', 'MOVE', 'OUTCOME_ARRIVED', 'OUTCOME_HOLD'} <= set(consts)
    for name, value in consts.items():
        assert getattr(run_data, name) == value, name


def test_a_default_command_is_a_stop_with_no_outcome():
    cmd = MotionCommand()
    assert cmd.mode == MotionCommand.STOP and cmd.outcome == MotionCommand.OUTCOME_NONE


def test_the_action_result_shares_the_final_outcomes():
    result = ApproachTag.Result
    for name in ('ARRIVED', 'NOT_FOUND', 'FAILED', 'CANCELED', 'SHUTDOWN'):
        assert getattr(result, f'OUTCOME_{name}') == getattr(MotionCommand, f'OUTCOME_{name}')
    assert set(run_data.FINAL_OUTCOMES) == {getattr(MotionCommand, f'OUTCOME_{n}') for n in (
        'ARRIVED', 'NOT_FOUND', 'FAILED', 'CANCELED', 'SHUTDOWN')}


def test_the_planner_knows_every_reason_the_executor_reports():
    from rfid_interfaces.msg import MotionResult
    from rfid_mpc_planner.approach import WindowReason

    reasons = {n.removeprefix('REASON_') for n in dir(MotionResult) if n.startswith('REASON_')}
    assert {'NONE', 'SAFETY_STOP', 'NO_BASE'} <= reasons
    assert reasons == {r.name for r in WindowReason}


def test_the_reader_fields_of_a_read_are_flagged_one_bit_each_and_none_by_default():
    from rfid_interfaces.msg import RfidRead

    bits = [getattr(RfidRead, n) for n in dir(RfidRead) if n.startswith('REPORTED_')]
    assert len(bits) == 7 and sorted(bits) == [1 << i for i in range(7)]
    # A publisher that predates the fields reports none of them.
    assert RfidRead().reported == 0 and RfidRead().antenna_port == 0
