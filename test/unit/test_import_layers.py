# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The package's imports: no cycles, yaw_predictor.LAYERS' order, no ROS where none belongs.

Read from the sources with ast, nothing imported: every import statement of every
module, inside functions too, relative ones resolved, and `from pkg import name` taken
as an import of the submodule pkg.name where there is one (else of pkg's __init__). So
the checks hold whatever else the test run has imported, and name the file and line.
"""

import ast
from collections import namedtuple
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / 'yaw_predictor'
ROOT = PACKAGE.name
ROS = {'rclpy', 'rcl_interfaces', 'builtin_interfaces', 'std_msgs', 'geometry_msgs',
       'sensor_msgs', 'diagnostic_msgs', 'rosgraph_msgs', 'rosidl_runtime_py'}
# What imports no ROS, directly or indirectly: the physics library's layers whole, and
# the rclpy-free parts of the others (the node's logic, tested without ROS in test/unit).
ROS_FREE_LAYERS = ('errors', 'theory', 'environment', 'flight', 'prediction', 'plotting')
ROS_FREE = ('io.series', 'ros.supervisor', 'ros.diagnostics', 'ros.forecast_runner',
            'ros.forecast_worker')
# Cycles waiting for their fix, each a frozenset of the module names exactly as found,
# with a comment saying who removes it; test_allowed_cycles_still_exist says when an
# entry can go. None is the rule.
ALLOWED_CYCLES = ()

Import = namedtuple('Import', 'target path line')


def _module_names():
    """Return {module name: source path}; a package is named by its __init__.py."""
    out = {}
    for path in sorted(PACKAGE.rglob('*.py')):
        parts = path.relative_to(PACKAGE.parent).with_suffix('').parts
        out['.'.join(parts[:-1] if parts[-1] == '__init__' else parts)] = path
    return out


MODULES = _module_names()


def _is_package(name):
    return MODULES[name].name == '__init__.py'


def _statements(source, package):
    """Yield (absolute module name, [imported names] or None, line) of a source's imports."""
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, None, node.lineno
        elif isinstance(node, ast.ImportFrom):
            module = node.module or ''
            if node.level:
                base = package.split('.')[:len(package.split('.')) - node.level + 1]
                module = '.'.join(base + ([module] if module else []))
            yield module, [a.name for a in node.names], node.lineno


def _scan():
    """Return ({module: [Import within the package]}, {module: [Import of ROS]}, [unresolved])."""
    own, ros, unresolved = {}, {}, []
    for name, path in MODULES.items():
        own[name], ros[name] = [], []
        rel = path.relative_to(PACKAGE.parent)
        package = name if _is_package(name) else name.rpartition('.')[0]
        for module, names, line in _statements(path.read_text(), package):
            top = module.split('.')[0]
            if top in ROS:
                ros[name].append(Import(module, rel, line))
            if top != ROOT:
                continue
            targets = [module] if names is None else [
                f'{module}.{n}' if f'{module}.{n}' in MODULES else module for n in names]
            for target in targets:
                if target not in MODULES:
                    unresolved.append(Import(target, rel, line))
                elif target != name:
                    own[name].append(Import(target, rel, line))
        own[name] = list(dict.fromkeys(own[name]))   # `from m import a, b`: one import of m
    return own, ros, sorted(set(unresolved))


IMPORTS, ROS_IMPORTS, UNRESOLVED = _scan()


def _strongly_connected(graph):
    """Return the strongly connected components of graph {node: set} with more than one node."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(v):
        # Tarjan's, recursive: as deep as the longest import chain, far below Python's limit.
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.add(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(frozenset(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def _under(name, package):
    """Return the direct child of package that holds module name, or None."""
    if not name.startswith(package + '.'):
        return None
    return package + '.' + name[len(package) + 1:].split('.')[0]


def import_cycles(imports, packages):
    """
    Return [(nodes, [Import]) of each cycle]: of modules, and of each package's children.

    imports: {module: [Import]}; packages: the package names. A package's children are
    its modules and subpackages, each subpackage standing for every module under it; so
    a cycle such as analysis -> plotting -> analysis is found even where no two modules
    import each other.
    """
    cycles = {}
    for package in (None, *packages):
        def node(m):
            return m if package is None else _under(m, package)

        graph = {}
        for m, imps in imports.items():
            for i in imps:
                if node(m) is not None and node(i.target) is not None \
                        and node(m) != node(i.target):
                    graph.setdefault(node(m), set()).add(node(i.target))
        for component in _strongly_connected(graph):
            cycles.setdefault(component, [
                i for m, imps in imports.items() if node(m) in component
                for i in imps if node(i.target) in component and node(i.target) != node(m)])
    return list(cycles.items())


PACKAGES = [m for m in MODULES if _is_package(m)]
CYCLES = import_cycles(IMPORTS, PACKAGES)


def _read_layers():
    """Return yaw_predictor.LAYERS, read from the source."""
    tree = ast.parse((PACKAGE / '__init__.py').read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and [t.id for t in node.targets] == ['LAYERS']:
            return ast.literal_eval(node.value)
    raise AssertionError('yaw_predictor/__init__.py defines no LAYERS')


LAYERS = _read_layers()


def _layer(name):
    """Return the layer (name directly under the package) of a module, or None for the root."""
    parts = name.split('.')
    return parts[1] if len(parts) > 1 else None


def _describe(imports):
    return '\n'.join(f'  {i.path}:{i.line} imports {i.target}' for i in imports)


def test_every_package_import_names_a_module():
    assert not UNRESOLVED, 'imports of no module of the package:\n' + _describe(UNRESOLVED)


def test_no_import_cycles():
    found = [(nodes, imps) for nodes, imps in CYCLES if nodes not in ALLOWED_CYCLES]
    assert not found, 'import cycles:\n' + '\n'.join(
        f'{" <-> ".join(sorted(nodes))}\n{_describe(imps)}' for nodes, imps in found)


def test_allowed_cycles_still_exist():
    found = {nodes for nodes, _ in CYCLES}
    gone = [sorted(c) for c in ALLOWED_CYCLES if c not in found]
    assert not gone, f'no longer cycles, take them off ALLOWED_CYCLES: {gone}'


def test_layers_name_every_part_of_the_package_once():
    parts = {_layer(m) for m in MODULES} - {None}
    assert len(set(LAYERS)) == len(LAYERS)
    assert set(LAYERS) == parts, (f'not in LAYERS: {sorted(parts - set(LAYERS))}; '
                                  f'no such part: {sorted(set(LAYERS) - parts)}')


def test_no_module_imports_a_higher_layer():
    rank = {layer: k for k, layer in enumerate(LAYERS)}
    rank[None] = len(LAYERS)   # the root's __init__, the public API, is above them all
    upward = [i._replace(target=f'{i.target} (layer {_layer(i.target)} above {_layer(m)})')
              for m, imps in IMPORTS.items() if _layer(m) is not None
              for i in imps if rank[_layer(i.target)] > rank[_layer(m)]]
    assert not upward, 'imports of a higher layer (yaw_predictor.LAYERS):\n' + \
        _describe(upward)


def ros_imports(module):
    """Return {ROS package: the import that brings it} over a module's import closure."""
    seen, todo, found = set(), [module], {}
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        # Importing a module runs its packages' __init__ first.
        parts = name.split('.')
        todo += ['.'.join(parts[:k]) for k in range(1, len(parts))]
        for i in ROS_IMPORTS[name]:
            found.setdefault(i.target.split('.')[0], i)
        todo += [i.target for i in IMPORTS[name]]
    return found


@pytest.mark.parametrize('module', sorted(
    [m for m in MODULES if _layer(m) in ROS_FREE_LAYERS] + [f'{ROOT}.{m}' for m in ROS_FREE]))
def test_module_imports_no_ros(module):
    found = ros_imports(module)
    assert found == {}, _describe(found.values())


def test_the_checks_see_what_is_there():
    # The node imports rclpy itself, params through io/messages.py's message types.
    found = ros_imports('yaw_predictor.ros.predictor_node')
    assert found['rclpy'].path == Path('yaw_predictor/ros/predictor_node.py')
    found = ros_imports('yaw_predictor.ros.params')
    assert found['geometry_msgs'].path == Path('yaw_predictor/io/messages.py')
    # Imports inside functions count, relative ones resolved against the package.
    source = 'def f():\n    from ..io import recordings\n    from . import job as j\n'
    assert list(_statements(source, 'yaw_predictor.prediction')) == [
        ('yaw_predictor.io', ['recordings'], 2), ('yaw_predictor.prediction', ['job'], 3)]
    # A cycle between packages with none between modules is found, named by its imports.
    there, back = Import('p.b.y', 'p/a/x.py', 1), Import('p.a.w', 'p/b/z.py', 2)
    modules = {'p.a.x': [there], 'p.a.w': [], 'p.b.y': [], 'p.b.z': [back]}
    assert import_cycles(modules, ['p', 'p.a', 'p.b']) == [
        (frozenset({'p.a', 'p.b'}), [there, back])]
    modules['p.b.y'] = [Import('p.a.x', 'p/b/y.py', 3)]
    assert frozenset({'p.a.x', 'p.b.y'}) in dict(import_cycles(modules, ['p']))
