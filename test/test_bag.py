"""Recording into a rosbag2 (MCAP): the writer alone, a recorded episode read back, campaigns.

The episode tests run ``launch_all --bag`` as users do (a process with its own ROS domain) on the
short world and read the bag back with rosbags' reader, independently of the writer's code.
"""

import json
import os
from pathlib import Path
import subprocess
import sys
from types import SimpleNamespace

import pytest
from rosbags.rosbag2 import Reader
import yaml

from dlgp_cbf_ros import campaign, launch_all
from dlgp_cbf_ros.bag import BagError, BagWriter, offered_qos, stack_topics, TYPESTORE
from dlgp_cbf_ros.launcher import parameters
from dlgp_cbf_ros.metrics import read_trajectory_csv
from dlgp_cbf_ros.sim.world import load_world

REPO = Path(__file__).resolve().parent.parent
SHORT_WORLD = REPO / 'worlds' / 'one_static.yaml'
# Topics the simulator and the stage nodes publish once per lockstep step.
# Metrics that measure this machine rather than the episode.
TIMING_KEYS = {'wall_time_s', 'mean_step_compute_ms', 'real_time_factor'}
STEP_TOPICS = ('/clock', '/odom', '/scan', '/sim/state', '/obstacle_grid', '/obstacle_memory',
               '/obstacle_cells', '/tracked_obstacles', '/barrier/constraint', '/cmd_vel',
               '/controller/status')


def serialize(message):
    return bytes(TYPESTORE.serialize_cdr(message, message.__msgtype__))


def clock_message(seconds):
    types = TYPESTORE.types
    stamp = types['builtin_interfaces/msg/Time'](sec=int(seconds),
                                                 nanosec=round(seconds % 1 * 1e9))
    return types['rosgraph_msgs/msg/Clock'](clock=stamp)


def twist_message(v, w):
    vector = TYPESTORE.types['geometry_msgs/msg/Vector3']
    return TYPESTORE.types['geometry_msgs/msg/Twist'](linear=vector(x=v, y=0.0, z=0.0),
                                                      angular=vector(x=0.0, y=0.0, z=w))


def read_bag(path):
    """Return ({topic: [(log time ns, message)]}, reader connections) of the bag at ``path``."""
    messages = {}
    with Reader(path) as reader:
        for connection, log_time, data in reader.messages():
            messages.setdefault(connection.topic, []).append(
                (log_time, TYPESTORE.deserialize_cdr(data, connection.msgtype)))
        connections = {c.topic: c for c in reader.connections}
    return messages, connections


# --- the writer alone ---------------------------------------------------------------------------

def test_written_bag_reads_back_with_each_message_at_the_clock_it_was_sent_under(tmp_path):
    writer = BagWriter(tmp_path / 'bag', stack_topics())
    # Sent in this order: cmd_vel_in, clock 1 s, cmd A, clock 2 s, clock 3 s, cmd B. The
    # recorder took cmd A after clock 2 s and cmd B before clock 3 s: each keeps the clock it
    # was sent under.
    writer.put('clock', serialize(clock_message(1.0)), sent_ns=100)
    writer.put('clock', serialize(clock_message(2.0)), sent_ns=300)
    writer.put('cmd_vel', serialize(twist_message(0.5, -0.25)), sent_ns=200)
    writer.put('cmd_vel', serialize(twist_message(0.25, 0.125)), sent_ns=400)
    writer.put('clock', serialize(clock_message(3.0)), sent_ns=350)
    writer.put('cmd_vel_in', serialize(twist_message(1.0, 0.0)), sent_ns=50)
    assert writer.close() == {**dict.fromkeys(writer.topics, 0), 'clock': 3, 'cmd_vel': 2,
                              'cmd_vel_in': 1}
    assert writer.queued == writer.written
    assert sorted(p.name for p in (tmp_path / 'bag').iterdir()) == ['bag.mcap', 'metadata.yaml']

    messages, connections = read_bag(tmp_path / 'bag')
    assert set(messages) == {'/clock', '/cmd_vel', '/cmd_vel_in'}
    commands = [(time, m.linear.x, m.angular.z) for time, m in messages['/cmd_vel']]
    assert commands == [(1_000_000_000, 0.5, -0.25), (3_000_000_000, 0.25, 0.125)]
    assert [time for time, _ in messages['/cmd_vel_in']] == [0]  # sent before any clock
    assert connections['/cmd_vel'].digest == TYPESTORE.hash_rihs01('geometry_msgs/msg/Twist')
    info = yaml.safe_load((tmp_path / 'bag' / 'metadata.yaml').read_text())
    info = info['rosbag2_bagfile_information']
    assert (info['version'], info['storage_identifier'], info['message_count']) == (9, 'mcap', 6)


def test_an_earlier_bag_is_replaced_but_no_other_directory(tmp_path):
    for value in (1.0, 2.0):
        writer = BagWriter(tmp_path / 'bag', stack_topics())
        writer.put('clock', serialize(clock_message(value)), sent_ns=1)
        writer.close()
    messages, _ = read_bag(tmp_path / 'bag')
    assert [m.clock.sec for _, m in messages['/clock']] == [2]
    (tmp_path / 'results').mkdir()
    (tmp_path / 'results' / 'metrics.json').write_text('{}')
    with pytest.raises(BagError, match='not a bag directory'):
        BagWriter(tmp_path / 'results', stack_topics())
    assert (tmp_path / 'results' / 'metrics.json').is_file()


def test_a_failed_write_is_raised_by_close_and_by_put_after_it(tmp_path):
    writer = BagWriter(tmp_path / 'bag', stack_topics())
    writer.put('clock', b'not a clock message', sent_ns=1)
    with pytest.raises(BagError, match='writing the bag'):
        writer.close()
    with pytest.raises(BagError, match='writing the bag'):
        writer.put('clock', serialize(clock_message(1.0)), sent_ns=2)
    with pytest.raises(KeyError):
        BagWriter(tmp_path / 'other', stack_topics()).put('no_such_topic', b'', sent_ns=0)


def test_optional_topics_and_stamped_commands_change_the_recorded_set():
    plain = {topic.name: topic for topic in stack_topics()}
    assert 'points' not in plain and plain['cmd_vel'].msgtype == 'geometry_msgs/msg/Twist'
    stamped = {topic.name: topic for topic in stack_topics(points=True, stamped_cmd=True,
                                                           stamped_cmd_in=True)}
    assert stamped['points'].msgtype == 'sensor_msgs/msg/PointCloud2'
    assert stamped['cmd_vel'].msgtype == stamped['cmd_vel_in'].msgtype == \
        'geometry_msgs/msg/TwistStamped'


# --- against rclpy ------------------------------------------------------------------------------

def test_offered_qos_keeps_the_publisher_policies():
    from dlgp_cbf_ros.nodes.qos import MAP_QOS, RELIABLE_QOS
    latched = offered_qos(MAP_QOS)
    assert (latched.history.name, latched.depth, latched.reliability.name,
            latched.durability.name) == ('KEEP_LAST', 1, 'RELIABLE', 'TRANSIENT_LOCAL')
    assert offered_qos(RELIABLE_QOS).durability.name == 'VOLATILE'


def test_type_store_definitions_hash_like_the_installed_message_packages(make_node):
    from dlgp_cbf_ros.recorder import message_class
    node = make_node('type_hashes')
    topics = stack_topics(points=True) + stack_topics(stamped_cmd=True)
    for index, topic in enumerate(topics):
        node.create_publisher(message_class(topic.msgtype), f'hash_{index}', 1)
        digest = node.get_publishers_info_by_topic(f'/hash_{index}')[0].topic_type_hash
        graph_hash = f'RIHS{digest.version:02d}_{bytes(digest.value).hex()}'
        assert graph_hash == TYPESTORE.hash_rihs01(topic.msgtype), topic.msgtype


# --- a recorded episode -------------------------------------------------------------------------

def launch(*arguments):
    env = dict(os.environ)
    env.pop('ROS_DOMAIN_ID', None)  # the launcher chooses its own
    result = subprocess.run([sys.executable, '-m', 'dlgp_cbf_ros.launch_all', *arguments],
                            cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    """One lockstep episode of the short world recorded with --bag (default place)."""
    out = tmp_path_factory.mktemp('recorded')
    launch('--world', str(SHORT_WORLD), '--out', str(out), '--bag', '--quiet', '--no-figures')
    messages, connections = read_bag(out / 'bag')
    return SimpleNamespace(out=out, messages=messages, connections=connections,
                           metrics=json.loads((out / 'metrics.json').read_text()),
                           rows=read_trajectory_csv(out / 'trajectory.csv'))


def test_bag_holds_every_message_the_recorder_received(recorded):
    received = {f'/{topic}': count for topic, count in recorded.metrics['bag_messages'].items()
                if count}
    assert {topic: len(messages) for topic, messages in recorded.messages.items()} == received
    info = yaml.safe_load((recorded.out / 'bag' / 'metadata.yaml').read_text())
    assert {entry['topic_metadata']['name']: entry['message_count'] for entry in
            info['rosbag2_bagfile_information']['topics_with_message_count']} == received
    # One message per step on every step topic, as many as the trajectory has rows.
    assert {topic: len(recorded.messages[topic]) for topic in STEP_TOPICS} == \
        dict.fromkeys(STEP_TOPICS, len(recorded.rows))
    assert {'/sim/obstacles', '/tracked_obstacles/markers', '/diagnostics'} <= set(received)


def test_bag_content_matches_the_trajectory(recorded):
    rows, messages = recorded.rows, recorded.messages
    commands = [message.linear.x for _, message in messages['/cmd_vel']]
    assert commands == [row['cmd_v'] for row in rows]
    assert [message.angular.z for _, message in messages['/cmd_vel']] == \
        [row['cmd_w'] for row in rows]
    last_time, last_odom = messages['/odom'][-1]
    assert (last_odom.pose.pose.position.x, last_odom.pose.pose.position.y) == \
        (rows[-1]['x'], rows[-1]['y'])
    assert last_time == round(rows[-1]['time'] * 1e9)
    assert messages['/sim/episode'][-1][1].message == 'goal_reached'
    assert recorded.metrics['reached_goal']


def test_every_stamped_message_is_logged_at_its_stamp(recorded):
    for topic, messages in recorded.messages.items():
        for log_time, message in messages:
            if hasattr(message, 'header') and topic != '/diagnostics':
                stamp = message.header.stamp
                assert log_time == stamp.sec * 1_000_000_000 + stamp.nanosec, topic


def test_bag_records_the_publishers_qos_for_playback(recorded):
    for topic, durability in (('/obstacle_memory', 'TRANSIENT_LOCAL'), ('/scan', 'VOLATILE')):
        offered = recorded.connections[topic].ext.offered_qos_profiles
        assert [qos.durability.name for qos in offered] == [durability]


def test_recording_does_not_change_the_episode(recorded, tmp_path):
    launch('--world', str(SHORT_WORLD), '--out', str(tmp_path), '--quiet', '--no-figures')
    plain = json.loads((tmp_path / 'metrics.json').read_text())
    assert 'bag_messages' not in plain and not (tmp_path / 'bag').exists()
    assert {key: value for key, value in recorded.metrics.items()
            if key not in TIMING_KEYS | {'bag_messages'}} == \
        {key: value for key, value in plain.items() if key not in TIMING_KEYS}

    def episode_columns(rows):  # the step compute time measures this machine
        return [{k: v for k, v in row.items() if k != 'step_compute_ms'} for row in rows]
    assert episode_columns(read_trajectory_csv(tmp_path / 'trajectory.csv')) == \
        episode_columns(recorded.rows)


def test_separate_processes_record_the_same_steps(recorded, tmp_path):
    launch('--world', str(SHORT_WORLD), '--out', str(tmp_path), '--bag', str(tmp_path / 'b'),
           '--processes', '--quiet', '--no-figures')
    messages, _ = read_bag(tmp_path / 'b')
    assert {topic: len(messages[topic]) for topic in STEP_TOPICS} == \
        {topic: len(recorded.messages[topic]) for topic in STEP_TOPICS}
    assert [m.linear.x for _, m in messages['/cmd_vel']] == \
        [m.linear.x for _, m in recorded.messages['/cmd_vel']]


def test_bag_arguments_are_checked_and_reach_the_simulator():
    for arguments in (['--bag-points'], ['--bag', 'episode.mcap']):
        with pytest.raises(SystemExit) as exit_info:
            launch_all.parse_args(['--world', str(SHORT_WORLD), *arguments])
        assert exit_info.value.code == 2
    plain = launch_all.parse_args(['--world', str(SHORT_WORLD)])
    bagged = launch_all.parse_args(['--world', str(SHORT_WORLD), '--bag', '--bag-points'])
    assert bagged.bag == launch_all.DEFAULT_BAG
    world = load_world(SHORT_WORLD)
    sim_plain, sim_bagged = (parameters.run_overrides(args, world)['sim_node']['ros__parameters']
                             for args in (plain, bagged))
    # The simulator waits for the bag recorder's odom reader too, and publishes points for it.
    assert sim_bagged['min_odom_subscribers'] == sim_plain['min_odom_subscribers'] + 1
    assert sim_bagged['publish_points'] and 'publish_points' not in sim_plain


# --- campaigns ----------------------------------------------------------------------------------

@pytest.mark.parametrize('policy, kept', [('failed', {'collided'}),
                                          ('all', {'reached', 'collided'}),
                                          ('none', set())])
def test_campaign_keeps_the_bags_its_policy_asks_for(tmp_path, monkeypatch, policy, kept):
    def fake_launch_all(arguments, timeout):
        out = Path(arguments[arguments.index('--out') + 1])
        out.mkdir(parents=True)
        reached = out.name == 'reached'
        (out / 'metrics.json').write_text(json.dumps({'reached_goal': reached,
                                                      'collided': not reached}))
        if '--bag' in arguments:
            (out / launch_all.BAG_DIR_NAME).mkdir()
        return 0, ''
    monkeypatch.setattr(campaign, 'run_launch_all', fake_launch_all)
    for name in ('reached', 'collided'):
        campaign.run_job(campaign.Job('w.yaml', 'dlgp_cbf', 0, str(tmp_path / name), bag=policy))
    assert {name for name in ('reached', 'collided')
            if (tmp_path / name / launch_all.BAG_DIR_NAME).is_dir()} == kept
    assert campaign.parse_args(['--worlds', str(SHORT_WORLD)]).bag == 'none'
