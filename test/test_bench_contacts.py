"""Contact analysis of a campaign: bearing of the contact from the heading, h before it."""

import csv
import json

import pytest

from dlgp_cbf_ros.bench.contacts import campaign_contacts, main

COLUMNS = ('time', 'x', 'y', 'yaw', 'v', 'w', 'h', 'status', 'contact_time', 'contact_x',
           'contact_y', 'contact_robot_x', 'contact_robot_y')


def write_run(out, world, collided, yaw, contact_offset):
    run = out / 'runs' / world / 'dlgp_cbf_plus'
    run.mkdir(parents=True)
    (run / 'metrics.json').write_text(json.dumps({
        'world': world, 'method': 'dlgp_cbf_plus', 'collided': collided,
        'at_fault_collision': collided, 'contact_obstacle_speed_m_s': 0.0 if collided else None}))
    rows = [{'time': 0.0, 'x': 1.0, 'y': 2.0, 'yaw': yaw, 'v': 0.4, 'w': 1.0, 'h': 0.12,
             'status': 'solved'},
            {'time': 0.1, 'x': 1.0, 'y': 2.0, 'yaw': yaw, 'v': 0.0, 'w': 0.0, 'h': 0.2,
             'status': 'solved'}]
    if collided:
        rows[1].update(contact_time=0.1, contact_robot_x=1.0, contact_robot_y=2.0,
                       contact_x=1.0 + contact_offset[0], contact_y=2.0 + contact_offset[1])
    with open(run / 'trajectory.csv', 'w', newline='') as handle:
        writer = csv.DictWriter(handle, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)


def test_contacts_give_the_bearing_from_the_heading_and_h_one_step_before(tmp_path):
    write_run(tmp_path, 'w_left', True, 0.5, (-0.1, 0.0))      # contact at 180 deg in odom
    write_run(tmp_path, 'w_right', True, 3.0, (0.0, 0.1))      # at 90 deg, heading 172 deg
    write_run(tmp_path, 'w_free', False, 0.0, (0.0, 0.0))
    records = campaign_contacts(tmp_path)
    assert [record['world'] for record in records] == ['w_left', 'w_right']
    assert records[0]['bearing_deg'] == pytest.approx(180.0 - 28.6478897565, abs=1e-6)
    assert records[1]['bearing_deg'] == pytest.approx(90.0 - 171.887338539, abs=1e-6)
    assert records[0]['h_before'] == 0.12 and records[0]['v'] == 0.4


def test_contacts_refuses_a_directory_that_is_not_a_campaign(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main([str(tmp_path)])
    assert exit_info.value.code == 2 and 'not a campaign' in capsys.readouterr().err
