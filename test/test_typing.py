"""Type hints: the public API of the core is annotated, and mypy checks the core."""

import ast
from pathlib import Path

import manip_design

PACKAGE_DIR = Path(manip_design.__file__).parent
# The ROS layer is typed where it converts (ros/conversions/); the core is typed whole.
UNCHECKED = ('ros',)


def public_functions(tree):
    """Yield (name, node) of the module's public functions and public methods of classes."""
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            yield node.name, node
        elif isinstance(node, ast.ClassDef) and not node.name.startswith('_'):
            for item in node.body:
                if isinstance(item, (ast.FunctionDef, ast.AsyncFunctionDef)) and (
                        not item.name.startswith('_') or item.name == '__init__'):
                    yield f'{node.name}.{item.name}', item


def missing_annotations(node):
    arguments = node.args
    names = [arg for arg in arguments.posonlyargs + arguments.args + arguments.kwonlyargs
             if arg.arg not in ('self', 'cls')]
    names += [arg for arg in (arguments.vararg, arguments.kwarg) if arg is not None]
    missing = [arg.arg for arg in names if arg.annotation is None]
    if node.returns is None:
        missing.append('return')
    return missing


def test_the_public_api_of_the_core_is_annotated():
    offenders = []
    for path in sorted(PACKAGE_DIR.rglob('*.py')):
        relative = path.relative_to(PACKAGE_DIR)
        if relative.parts[0] in UNCHECKED:
            continue
        tree = ast.parse(path.read_text(encoding='utf-8'))
        for name, node in public_functions(tree):
            if name.startswith('_'):
                continue
            missing = missing_annotations(node)
            if missing:
                offenders.append(f'{relative}:{node.lineno} {name}: {", ".join(missing)}')
    assert not offenders, '\n'.join(offenders)
