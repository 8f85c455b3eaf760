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


def _runs_at_import(tree) -> list[str]:
    """Return the top-level statements of a module that do work when it is loaded."""
    import ast
    quiet = (ast.Import, ast.ImportFrom, ast.FunctionDef, ast.ClassDef, ast.Assign, ast.AnnAssign)
    found = []
    for node in tree.body:
        docstring = isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant)
        guard = isinstance(node, ast.If) and ast.unparse(node.test) == "__name__ == '__main__'"
        if not (isinstance(node, quiet) or docstring or guard):
            found.append(f'line {node.lineno}: {ast.unparse(node).splitlines()[0]}')
    return found


def test_scripts_do_nothing_when_a_child_process_loads_them():
    # a process that multiprocessing or a Dask worker spawns loads the parent's main file again
    # (as __mp_main__): `make study` ran the whole study again in each worker, whose harnesses then
    # talked to the parent's, and failed
    import ast
    scripts = sorted((ROOT / 'bench').glob('*.py')) + sorted(
        (ROOT / 'stickslip_ros' / 'tools').glob('*.py'))
    assert len(scripts) > 10
    bad = {p.name: found for p in scripts if (found := _runs_at_import(ast.parse(p.read_text())))}
    assert not bad, bad
