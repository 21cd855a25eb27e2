"""Packaged parameter files name only parameters the nodes declare (rclpy ignores typos)."""

from pathlib import Path

import pytest
import yaml

from dlgp_cbf_ros.nodes import barrier_node, controller_node, perception_node, sim_node

CONFIG = Path(__file__).resolve().parent.parent / 'config'
DECLARED = {
    'sim_node': sim_node.PARAMETERS,
    'perception_node': perception_node.PARAMETERS,
    'barrier_node': barrier_node.PARAMETERS,
    'controller_node': controller_node.PARAMETERS,
}
BUILT_IN = {'use_sim_time'}


@pytest.mark.parametrize('path', sorted(CONFIG.glob('*.yaml')), ids=lambda p: p.name)
def test_every_key_of_a_parameter_file_is_a_declared_parameter(path):
    sections = yaml.safe_load(path.read_text())
    assert sections, f'{path.name} is empty'
    for node_name, section in sections.items():
        keys = set(section['ros__parameters'])
        if node_name == '/**':
            declared_somewhere = set().union(*({s.name for s in specs}
                                               for specs in DECLARED.values()))
            assert keys - BUILT_IN <= declared_somewhere, path.name
        else:
            names = {spec.name for spec in DECLARED[node_name]}
            assert keys - BUILT_IN <= names, (path.name, sorted(keys - BUILT_IN - names))


@pytest.mark.parametrize('path', sorted(CONFIG.glob('*.yaml')), ids=lambda p: p.name)
def test_parameter_file_values_respect_the_declared_ranges_and_choices(path):
    sections = yaml.safe_load(path.read_text())
    for node_name, section in sections.items():
        if node_name == '/**':
            continue
        specs = {spec.name: spec for spec in DECLARED[node_name]}
        for key, value in section['ros__parameters'].items():
            spec = specs.get(key)
            if spec is None:
                continue
            if spec.choices:
                assert value in spec.choices, (path.name, key, value)
            if spec.low is not None and isinstance(value, (int, float)):
                assert spec.low <= value <= spec.high, (path.name, key, value)
