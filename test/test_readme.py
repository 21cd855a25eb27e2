"""The README stays true: set-up commands first, CI runs the tests, tables match the code."""

from pathlib import Path
import re

import pytest

from dlgp_cbf_ros.nodes import barrier_node, controller_node, perception_node, sim_node
from dlgp_cbf_ros.nodes.common import format_parameter_table

REPO = Path(__file__).resolve().parent.parent
README = (REPO / 'README.md').read_text()


def test_first_lines_give_the_demo_and_test_commands_and_ci_runs_the_test_command():
    first_lines = README.splitlines()[:4]
    assert any(line.strip().startswith('make demo') for line in first_lines)
    assert any(line.strip().startswith('make test') for line in first_lines)
    ci = (REPO / '.ci' / 'run').read_text()
    assert re.search(r'^make test$', ci, re.MULTILINE)


@pytest.mark.parametrize('module', [sim_node, perception_node, barrier_node, controller_node],
                         ids=lambda m: m.__name__.rsplit('.', 1)[1])
def test_readme_parameter_table_is_the_one_generated_from_the_node(module):
    assert format_parameter_table(module.PARAMETERS) in README


def test_every_image_the_readme_shows_is_in_the_repository():
    images = re.findall(r'!\[[^\]]*\]\(([^)]+)\)', README)
    assert images
    for image in images:
        assert (REPO / image).is_file(), image
