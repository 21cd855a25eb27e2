"""The package installs as ROS 2 users expect: package.xml, colcon build, ``ros2 run`` lookup."""

import os
from pathlib import Path
import subprocess
import sys
import warnings

import pytest

REPO = Path(__file__).resolve().parent.parent
EXECUTABLES = ('sim_node', 'perception_node', 'barrier_node', 'controller_node', 'driver_node',
               'launch_all',
               'experiment', 'campaign')


def test_package_xml_parses_without_warnings():
    from catkin_pkg.package import parse_package
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        package = parse_package(str(REPO / 'package.xml'), warnings=(messages := []))
    assert messages == []
    assert package.package_format == 3
    assert package.get_build_type() == 'ament_python'
    exec_names = {dep.name for dep in package.exec_depends}
    assert {'rclpy', 'sensor_msgs', 'nav_msgs', 'geometry_msgs', 'std_msgs', 'visualization_msgs',
            'rosgraph_msgs', 'python3-numpy'} <= exec_names


@pytest.fixture(scope='module')
def colcon_install(tmp_path_factory):
    """Build the package with colcon into a throw-away workspace; return its install prefix."""
    workspace = tmp_path_factory.mktemp('colcon_ws')
    colcon = Path(sys.executable).with_name('colcon')
    result = subprocess.run(
        [str(colcon), '--log-base', 'log', 'build', '--paths', str(REPO),
         '--build-base', 'build', '--install-base', 'install'],
        cwd=workspace, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    return workspace / 'install'


def test_colcon_build_installs_one_executable_per_node_and_the_share_files(colcon_install):
    lib = colcon_install / 'dlgp_cbf_ros' / 'lib' / 'dlgp_cbf_ros'
    assert sorted(p.name for p in lib.iterdir()) == sorted(EXECUTABLES)
    share = colcon_install / 'dlgp_cbf_ros' / 'share' / 'dlgp_cbf_ros'
    assert (share / 'package.xml').is_file()
    assert (share / 'worlds' / 'paper.yaml').is_file()
    assert (share / 'config' / 'common.yaml').is_file()
    assert (colcon_install / 'dlgp_cbf_ros' / 'share' / 'ament_index' / 'resource_index'
            / 'packages' / 'dlgp_cbf_ros').is_file()


@pytest.mark.parametrize('executable', EXECUTABLES)
def test_ros2_run_resolution_finds_and_starts_each_executable(colcon_install, executable):
    prefix = colcon_install / 'dlgp_cbf_ros'
    site = next((prefix / 'lib').glob('python3*/site-packages'))
    env = dict(os.environ, AMENT_PREFIX_PATH=str(prefix),
               PYTHONPATH=os.pathsep.join([str(site)] + sys.path[1:]))
    # Resolve exactly as `ros2 run` does, in a clean interpreter that sees only the install.
    resolve = ('from ament_index_python.packages import get_package_prefix; '
               "print(get_package_prefix('dlgp_cbf_ros'))")
    found = subprocess.run([sys.executable, '-c', resolve], env=env, capture_output=True,
                           text=True, timeout=60, cwd='/')
    assert found.returncode == 0, found.stderr
    assert Path(found.stdout.strip()) == prefix
    exe = Path(found.stdout.strip()) / 'lib' / 'dlgp_cbf_ros' / executable
    started = subprocess.run([str(exe), '--help'], env=env, capture_output=True, text=True,
                             timeout=120, cwd='/')
    assert started.returncode == 0, started.stdout + started.stderr
    assert 'usage' in started.stdout.lower() or 'parameters' in started.stdout.lower()
