"""Atomic writes: the old file or the whole new one, never a part, and no temporary file left."""

import pytest

from dlgp_cbf_ros.atomic import write_atomic


def test_write_atomic_replaces_the_file_and_leaves_nothing_else(tmp_path):
    path = tmp_path / 'metrics.json'
    path.write_text('old')
    write_atomic(path, '{"reached_goal": true}\n')
    assert path.read_text() == '{"reached_goal": true}\n'
    assert [p.name for p in tmp_path.iterdir()] == ['metrics.json']


def test_a_failed_write_keeps_the_old_file_and_removes_its_temporary(tmp_path):
    path = tmp_path / 'runs.jsonl'
    path.write_text('old')
    with pytest.raises(TypeError):
        write_atomic(path, b'not text')
    assert path.read_text() == 'old'
    assert [p.name for p in tmp_path.iterdir()] == ['runs.jsonl']
