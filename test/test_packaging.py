"""
The package as a colcon or pip user meets it.

Every third-party import declared where each looks.
"""

import ast
import importlib
import pathlib
import re
import sys

import pytest
import rclpy
import yaml
from rclpy.context import Context

ROOT = pathlib.Path(__file__).resolve().parent.parent
# import name -> (package.xml key, pip distribution); ROS packages are their own keys
PYTHON = {
    'numpy': ('python3-numpy', 'numpy'),
    'scipy': ('python3-scipy', 'scipy'),
    'yaml': ('python3-yaml', 'PyYAML'),
    'serial': ('python3-serial', 'pyserial'),
    'matplotlib': ('python3-matplotlib', 'matplotlib'),
    'rosbags': ('python3-rosbags-pip', 'rosbags'),
    'numba': ('python3-numba', 'numba'),
}
# extras imported only where they are used: the NI-DAQmx backend when it is chosen, Dask by the
# studies (which run serially without it)
OPTIONAL = {'nidaqmx', 'distributed'}


def third_party_imports() -> dict[str, str]:
    """Top-level module -> a file that imports it, over the whole package."""
    found = {}
    for path in sorted((ROOT / 'stickslip_ros').rglob('*.py')):
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module] if isinstance(node, ast.ImportFrom) and node.level == 0 else [])
            for name in names:
                top = name.split('.')[0]
                if top not in sys.stdlib_module_names and top != 'stickslip_ros':
                    found.setdefault(top, str(path.relative_to(ROOT)))
    return found


def test_every_import_is_declared_in_package_xml_and_setup_py():
    xml = set(re.findall(r'<(?:exec_)?depend>([^<]+)</', (ROOT / 'package.xml').read_text()))
    setup = (ROOT / 'setup.py').read_text()
    extras = re.search(r'extras_require=\{(.*?)\}', setup, re.S).group(1)
    requires = set(
        re.findall(
            r"'([A-Za-z0-9_.-]+)[<>=!~]",
            re.search(r'install_requires=\[(.*?)\]', setup, re.S).group(1),
        )
    )
    imports = third_party_imports()
    assert {'rclpy', 'numpy', 'rosbags'} <= set(imports)   # the walk sees the package
    for module, where in imports.items():
        if module in OPTIONAL:
            assert f"'{module}" in extras, (module, where)
        elif module in PYTHON:
            key, dist = PYTHON[module]
            assert key in xml, f'{module} (imported in {where}) is not in package.xml as {key}'
            assert (
                dist in requires
            ), f'{module} (imported in {where}) is not in setup.py install_requires'
        else:   # a ROS package: rosdep resolves it by its own name
            assert (
                module in xml
            ), f'{module} (imported in {where}) is not an exec_depend of package.xml'


@pytest.mark.parametrize('node_class, file, name, value', [
    ('stickslip_ros.ros.controller_node:ControllerNode', 'controller.yaml', 'effort_limit', 33.0),
    ('stickslip_ros.ros.rig_node:RigNode', 'rig.yaml', 'command_timeout', 0.25),
])
def test_the_shipped_configs_apply_under_a_namespace(tmp_path, node_class, file, name, value):
    """The shipped YAML, one value changed, loads into the node started with -r __ns:=/left."""
    doc = yaml.safe_load((ROOT / 'config' / file).read_text())
    (key, section), = doc.items()
    section['ros__parameters'][name] = value
    path = tmp_path / file
    path.write_text(yaml.safe_dump({key: section}))
    module, cls = node_class.split(':')
    ctx = Context()
    rclpy.init(
        context=ctx, args=['test', '--ros-args', '--params-file', str(path), '-r', '__ns:=/left']
    )
    try:
        node = getattr(importlib.import_module(module), cls)(context=ctx)
        assert node.get_fully_qualified_name() == f'/left/{file.removesuffix(".yaml")}'
        assert node.get_parameter(name).value == value
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


def test_doc_interface_lists_the_parameters_the_nodes_declare():
    from stickslip_ros.tools import interface
    text = interface.DOC.read_text()
    assert (
        interface.current(text) == text
    ), 'doc/interface.md is stale: python -m stickslip_ros.tools.interface'
    assert '`friction.coulomb`' in text and '`experiment.tracking_kd`' in text


def test_the_docs_refer_to_nothing_outside_the_repository():
    for path in [ROOT / 'README.md', *sorted((ROOT / 'doc').glob('*.md'))]:
        assert '../shared' not in path.read_text(), path


def test_the_nodes_announce_often_unless_the_user_chose_a_fast_dds_profile(tmp_path, monkeypatch):
    import subprocess
    import xml.etree.ElementTree as ET

    from stickslip_ros.ros.discovery import PROFILE, announce_often
    monkeypatch.chdir(tmp_path)
    env = {}
    assert announce_often(env) and env['FASTRTPS_DEFAULT_PROFILES_FILE'] == str(PROFILE)
    ns = {'p': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}
    period = ET.parse(PROFILE).find('.//p:leaseAnnouncement', ns)
    assert float(period.find('p:sec', ns).text) + float(period.find('p:nanosec', ns).text) * 1e-9 \
        == pytest.approx(0.1)
    for chosen in ({'FASTRTPS_DEFAULT_PROFILES_FILE': 'mine.xml'},
                   {'FASTDDS_DEFAULT_PROFILES_FILE': 'mine.xml'},
                   {'RMW_IMPLEMENTATION': 'rmw_cyclonedds_cpp'}):
        env = dict(chosen)
        assert not announce_often(env) and env == chosen
    (tmp_path / 'DEFAULT_FASTRTPS_PROFILES.xml').write_text('<profiles/>')
    assert not announce_often({})
    # Fast DDS reads the profile as the executables use it: a node comes up, no parse error
    run = subprocess.run(
        [sys.executable, '-c', 'import rclpy; from stickslip_ros.ros.discovery import '
         'announce_often; announce_often(); rclpy.init(); '
         "rclpy.create_node('profiled').destroy_node(); rclpy.shutdown(); print('up')"],
        cwd=ROOT, capture_output=True, text=True, timeout=60)
    said = run.stdout + run.stderr   # Fast DDS says 'XMLPARSER Error' and goes on without it
    assert run.returncode == 0 and run.stdout.strip().endswith('up') and 'XML' not in said, said
