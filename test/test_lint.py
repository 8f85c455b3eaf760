"""
The code passes the ROS 2 linters' checks, as ``colcon test`` runs them on ament packages.

flake8 at 99 columns (ament_flake8's line length; pycodestyle, pyflakes and mccabe codes only,
whatever plugins the machine has) and pydocstyle with the ament convention (ament_pep257's
default: every check but those that ask for a docstring on everything, D203, D212 and D404).
"""

import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
SOURCES = ['stickslip_ros', 'test', 'bench', 'launch', 'setup.py']
AMENT_PEP257_IGNORE = ['D100', 'D101', 'D102', 'D103', 'D104', 'D105', 'D106', 'D107',
                       'D203', 'D212', 'D404']


def python_files() -> list[str]:
    files = []
    for name in SOURCES:
        path = ROOT / name
        files += [str(path)] if path.is_file() else sorted(str(p) for p in path.rglob('*.py'))
    return files


def test_flake8_at_99_columns(capsys):
    legacy = pytest.importorskip('flake8.api.legacy', reason='flake8 is not installed')
    style = legacy.get_style_guide(max_line_length=99, select=['E', 'W', 'F', 'C90'],
                                   extend_ignore=['W503', 'W504'])
    report = style.check_files(python_files())
    assert report.total_errors == 0, capsys.readouterr().out


def test_pep257_ament_convention():
    pydocstyle = pytest.importorskip('pydocstyle', reason='pydocstyle is not installed')
    files = python_files()
    assert len(files) > 50   # the walk sees the package
    errors = [str(e) for e in pydocstyle.check(files, ignore=AMENT_PEP257_IGNORE)]
    assert not errors, '\n'.join(errors)
