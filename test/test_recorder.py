"""Episode recorder: which row a controller status is filed in."""

from diagnostic_msgs.msg import DiagnosticStatus

from dlgp_cbf_ros.nodes.messages import make_status
from dlgp_cbf_ros.recorder import EpisodeRecorder


def state(time):
    return make_status('sim', DiagnosticStatus.OK, 'running', {'time': time, 'x': time})


def status(h, stamp=None):
    values = {'h': h, 'status': 'solved'}
    if stamp is not None:
        values['stamp'] = stamp
    return make_status('controller', DiagnosticStatus.OK, 'solved', values)


def recorded_h(messages, ros_context):
    recorder = EpisodeRecorder(context=ros_context, progress=False)
    try:
        for kind, message in messages:
            (recorder._on_state if kind == 'state' else recorder._on_status)(message)
        return [row['h'] for row in recorder.rows]
    finally:
        recorder.destroy_node()


def test_a_status_that_comes_after_the_next_state_is_filed_in_the_row_of_its_stamp(
        ros_context):
    # Between processes: the state of step 1 overtook the status of step 0.
    messages = [('state', state(0.0)), ('state', state(0.1)),
                ('status', status(0.5, stamp=0.0)), ('status', status(0.4, stamp=0.1))]
    assert recorded_h(messages, ros_context) == [0.5, 0.4]


def test_a_second_status_of_a_filled_row_is_not_filed_in_another_row(ros_context):
    messages = [('state', state(0.0)), ('status', status(0.5, stamp=0.0)),
                ('state', state(0.1)), ('status', status(0.3, stamp=0.0))]
    assert recorded_h(messages, ros_context) == [0.5, None]


def test_a_status_without_a_stamp_or_of_no_recent_row_fills_the_newest_row(ros_context):
    messages = [('state', state(0.0)), ('state', state(0.1)), ('status', status(0.5)),
                ('state', state(0.2)), ('status', status(0.2, stamp=7.0))]
    assert recorded_h(messages, ros_context) == [None, 0.5, 0.2]


def test_a_status_that_comes_before_the_state_of_its_step_waits_for_its_row(ros_context):
    # Between processes: the status of step 2 overtook the state of step 2.
    messages = [('state', state(0.0)), ('state', state(0.1)), ('status', status(0.5, stamp=0.0)),
                ('status', status(0.4, stamp=0.1)), ('status', status(0.6, stamp=0.2)),
                ('state', state(0.2))]
    assert recorded_h(messages, ros_context) == [0.5, 0.4, 0.6]
