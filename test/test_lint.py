"""ament_python linters as tests: flake8 (ament settings) and pep257 (pydocstyle)."""

from pathlib import Path
import subprocess
import sys

REPO = Path(__file__).resolve().parent.parent
SOURCES = ['dlgp_cbf_ros', 'test', 'setup.py']


def test_flake8_reports_no_problem():
    result = subprocess.run([sys.executable, '-m', 'flake8', *SOURCES], cwd=REPO,
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


def test_pep257_reports_no_problem():
    result = subprocess.run([sys.executable, '-m', 'pydocstyle', *SOURCES], cwd=REPO,
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
