"""Every package.xml declares what its package imports (ROS-free: reads files only).

A module's imports are read with ``ast``; each top-level name that is not the standard
library nor the package itself must be an ``exec_depend`` (or ``depend``) of the package, and
each name its tests import a ``test_depend`` (or an exec one). Python libraries are named by
their rosdep keys. Interface packages declare every package their definitions name.
"""

from __future__ import annotations

import ast
from pathlib import Path
import re
import sys
import xml.etree.ElementTree as ET

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = sorted(p.parent.name for p in ROOT.glob('*/package.xml'))

# Import name -> rosdep key, for what is not a ROS package of the same name.
ROSDEP = {
    'numpy': 'python3-numpy',
    'scipy': 'python3-scipy',
    'yaml': 'python3-yaml',
    'serial': 'python3-serial',
    'matplotlib': 'python3-matplotlib',
    'pytest': 'python3-pytest',
    'hypothesis': 'python3-hypothesis',
    'rosbags': 'python3-rosbags-pip',
}
# PyPI-only libraries with no rosdep key: the manifest names them in a comment instead.
PIP_ONLY = {'dask', 'distributed', 'llrpkit'}
# The rosdep keys the manifests may name: each checked to be a key of rosdistro's
# rosdep/python.yaml (python3-rosbags-pip installs with pip; dask and distributed have none).
ROSDEP_KEYS = {'python3-numpy', 'python3-scipy', 'python3-yaml', 'python3-serial',
               'python3-matplotlib', 'python3-pytest', 'python3-hypothesis',
               'python3-rosbags-pip'}
# The ROS 2 Jazzy packages the manifests may name (each released in jazzy/distribution.yaml).
ROS_PACKAGES = {'rclpy', 'rcl_interfaces', 'lifecycle_msgs', 'builtin_interfaces', 'std_msgs',
                'geometry_msgs', 'nav_msgs', 'diagnostic_msgs', 'visualization_msgs',
                'rosgraph_msgs', 'action_msgs', 'tf2_msgs', 'ament_index_python', 'launch',
                'launch_ros', 'ros2launch', 'ament_cmake', 'rosidl_default_generators',
                'rosidl_default_runtime'}
# What a robot installs: the nodes, their cores and the bringup, never the evaluation tools.
ROBOT_PACKAGES = ['rfid_interfaces', 'rfid_core', 'rfid_ros', 'rfid_reader_driver',
                  'rfid_localizer', 'rfid_mpc_planner', 'rfid_motion', 'rfid_bringup']
DEPEND_TAGS = ('depend', 'exec_depend', 'build_depend', 'buildtool_depend', 'test_depend',
               'build_export_depend')
# Modules of the build itself, never imported at run time by a node.
IGNORED = {'setuptools'}


def _manifest(pkg: str) -> ET.Element:
    return ET.parse(ROOT / pkg / 'package.xml').getroot()


def _declared(pkg: str, *tags: str) -> set[str]:
    return {e.text.strip() for tag in tags for e in _manifest(pkg).iter(tag) if e.text}


def _imports(files: list[Path]) -> set[str]:
    names: set[str] = set()
    for path in files:
        tree = ast.parse(path.read_text(), str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names.update(a.name.split('.')[0] for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names.add(node.module.split('.')[0])
    return names


def _needed(pkg: str, names: set[str]) -> set[str]:
    local = {p.stem for p in (ROOT / pkg / 'test').glob('*.py')} | {'conftest'}
    out = set()
    for name in names - set(sys.stdlib_module_names) - IGNORED - local - {pkg}:
        out.add(ROSDEP.get(name, name))
    return out


def _python_packages() -> list[str]:
    return [p for p in PACKAGES if (ROOT / p / p).is_dir()]


def test_the_workspace_has_the_packages_the_readme_names():
    assert {'rfid_interfaces', 'rfid_core', 'rfid_ros', 'rfid_reader_driver', 'rfid_localizer',
            'rfid_mpc_planner', 'wmr_sim', 'rfid_sim', 'rfid_eval',
            'rfid_bringup'} <= set(PACKAGES)


@pytest.mark.parametrize('pkg', _python_packages())
def test_every_import_of_a_package_is_an_exec_depend(pkg):
    files = [f for f in (ROOT / pkg / pkg).rglob('*.py')]
    files += list((ROOT / pkg / 'launch').glob('*.py'))
    needed = _needed(pkg, _imports(files))
    declared = _declared(pkg, 'exec_depend', 'depend')
    text = (ROOT / pkg / 'package.xml').read_text()
    missing = {n for n in needed - declared if not (n in PIP_ONLY and n in text)}
    assert not missing, f'{pkg}/package.xml lacks exec_depend on {sorted(missing)}'


@pytest.mark.parametrize('pkg', _python_packages())
def test_every_import_of_a_packages_tests_is_declared(pkg):
    files = list((ROOT / pkg / 'test').glob('*.py'))
    needed = _needed(pkg, _imports(files))
    declared = _declared(pkg, 'exec_depend', 'depend', 'test_depend')
    text = (ROOT / pkg / 'package.xml').read_text()
    missing = {n for n in needed - declared if not (n in PIP_ONLY and n in text)}
    assert not missing, f'{pkg}/package.xml lacks test_depend on {sorted(missing)}'


@pytest.mark.parametrize('pkg', _python_packages())
def test_no_package_declares_what_it_never_imports(pkg):
    """A stale dependency (declared, never imported) misleads a packager."""
    files = [f for f in (ROOT / pkg / pkg).rglob('*.py')]
    files += list((ROOT / pkg / 'launch').glob('*.py'))
    files += list((ROOT / pkg / 'test').glob('*.py'))
    needed = _needed(pkg, _imports(files))
    declared = _declared(pkg, 'exec_depend', 'depend', 'test_depend')
    # Packages needed at run time without an import: the launch tools and message
    # packages of the installed config files.
    allowed = {'ros2launch', 'launch', 'launch_ros'}
    stale = declared - needed - allowed
    assert not stale, f'{pkg}/package.xml declares {sorted(stale)} but imports none of it'


def test_interface_definitions_declare_the_packages_they_name():
    pkg = 'rfid_interfaces'
    named: set[str] = set()
    for path in (ROOT / pkg).glob('*/*.*'):
        if path.suffix not in ('.msg', '.srv', '.action'):
            continue
        for line in path.read_text().splitlines():
            line = line.split('#')[0].strip()
            m = re.match(r'([A-Za-z_][\w]*)/[A-Z]\w*', line)
            if m:
                named.add(m.group(1))
        if path.suffix == '.action':
            named.add('action_msgs')
    declared = _declared(pkg, 'depend', 'build_depend', 'exec_depend')
    assert named - {pkg} <= declared, sorted(named - declared)


def test_the_interface_cmake_finds_what_the_manifest_declares():
    cmake = (ROOT / 'rfid_interfaces' / 'CMakeLists.txt').read_text()
    for dep in _declared('rfid_interfaces', 'depend'):
        assert f'find_package({dep} REQUIRED)' in cmake, dep


def _module_graph() -> dict[str, set[str]]:
    """Every project module (``pkg.mod``) and the project modules it imports."""
    modules: dict[str, Path] = {}
    for pkg in _python_packages():
        for path in (ROOT / pkg / pkg).rglob('*.py'):
            rel = path.relative_to(ROOT / pkg).with_suffix('')
            name = '.'.join(rel.parts)
            modules[name.removesuffix('.__init__')] = path
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        deps: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text())):
            targets = []
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                targets = [node.module] + [f'{node.module}.{a.name}' for a in node.names]
            elif isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            deps.update(t for t in targets if t in modules and t != name)
        graph[name] = deps
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}

    def visit(name: str, path: list[str]) -> list[str] | None:
        if state.get(name) == 1:
            return path[path.index(name):] + [name]
        if state.get(name) == 2:
            return None
        state[name] = 1
        for dep in sorted(graph.get(name, ())):
            found = visit(dep, path + [name])
            if found:
                return found
        state[name] = 2
        return None

    for name in sorted(graph):
        found = visit(name, [])
        if found:
            return found
    return None


def test_no_module_of_the_project_imports_one_that_imports_it_back():
    graph = _module_graph()
    assert 'rfid_mpc_planner.approach' in graph and 'rfid_core.settings' in graph
    cycle = _cycle(graph)
    assert cycle is None, 'import circle: ' + ' -> '.join(cycle)


def test_packages_depend_on_each_other_one_way():
    graph = _module_graph()
    packages: dict[str, set[str]] = {}
    for name, deps in graph.items():
        packages.setdefault(name.split('.')[0], set()).update(
            d.split('.')[0] for d in deps if d.split('.')[0] != name.split('.')[0])
    cycle = _cycle(packages)
    assert cycle is None, 'packages import each other: ' + ' -> '.join(cycle)
    # The simulated base is the robot: it knows nothing of the method that drives it.
    assert not packages['wmr_sim'] & {'rfid_localizer', 'rfid_mpc_planner', 'rfid_eval'}


def test_the_cycle_check_finds_a_cycle():
    assert _cycle({'a': {'b'}, 'b': {'c'}, 'c': {'a'}}) == ['a', 'b', 'c', 'a']
    assert _cycle({'a': {'b'}, 'b': set()}) is None


def _run_closure(pkg: str) -> set[str]:
    """The workspace packages ``pkg`` needs at run time, itself included (exec and plain
    depends, transitively)."""
    seen: set[str] = set()
    todo = [pkg]
    while todo:
        name = todo.pop()
        if name in seen or name not in PACKAGES:
            continue
        seen.add(name)
        todo.extend(_declared(name, 'exec_depend', 'depend'))
    return seen


@pytest.mark.parametrize('pkg', ROBOT_PACKAGES)
def test_the_robot_stack_does_not_need_the_evaluation_tools(pkg):
    """A robot install (rosdep, pip -r requirements/runtime.txt) brings no Dask."""
    needs = _run_closure(pkg)
    assert 'rfid_eval' not in needs, f'{pkg} needs rfid_eval: {sorted(needs)}'
    assert not needs & {'wmr_sim'}, f'{pkg} needs the simulator: {sorted(needs)}'


@pytest.mark.parametrize('pkg', ['rfid_core', 'rfid_ros', 'rfid_localizer', 'rfid_mpc_planner',
                                 'rfid_motion'])
def test_the_belief_never_reaches_the_simulated_readers(pkg):
    """The models the nodes believe and the readers a simulation answers with stay apart."""
    assert 'rfid_sim' not in _run_closure(pkg), sorted(_run_closure(pkg))


def test_the_closure_sees_a_dependency_two_steps_away():
    assert 'rfid_ros' not in _declared('rfid_eval', 'exec_depend', 'depend')
    assert {'rfid_eval', 'rfid_motion', 'rfid_ros'} <= _run_closure('rfid_eval')


@pytest.mark.parametrize('pkg', PACKAGES)
def test_every_dependency_resolves_with_rosdep_on_jazzy(pkg):
    """``rosdep install --from-paths . -i`` resolves each name: a package of this workspace,
    one of ROS 2 Jazzy, or a key of the rosdep database."""
    declared = _declared(pkg, *DEPEND_TAGS)
    unknown = declared - set(PACKAGES) - ROS_PACKAGES - ROSDEP_KEYS
    assert not unknown, f'{pkg}/package.xml names {sorted(unknown)}: no rosdep key resolves it'


def test_the_vendored_stand_ins_resolve_too():
    for path in ROOT.glob('vendor/*/package.xml'):
        root = ET.parse(path).getroot()
        declared = {e.text.strip() for tag in DEPEND_TAGS for e in root.iter(tag) if e.text}
        assert declared <= ROS_PACKAGES, (path, sorted(declared - ROS_PACKAGES))


def test_the_robot_requirements_bring_no_dask():
    """pip's route mirrors rosdep's: the robot's file has no evaluation-only library."""
    def names(path: Path) -> set[str]:
        out = set()
        for line in path.read_text().splitlines():
            line = line.split('#')[0].strip()
            if line and not line.startswith('-'):
                out.add(re.split(r'[=<>~!\[ ;]', line)[0].lower())
        return out

    robot = names(ROOT / 'requirements' / 'runtime.txt')
    assert {'numpy', 'scipy', 'pyserial', 'pyyaml', 'rosbags', 'matplotlib'} <= robot
    assert not robot & {'dask', 'distributed'}
    assert {'dask', 'distributed'} <= names(ROOT / 'requirements' / 'eval.txt')
