"""The model's modules import each other in layers: no module reaches, at run time, one that imports it back."""

import ast
import pathlib

MODEL = pathlib.Path(__file__).resolve().parents[2] / 'flop_ros' / 'model'


def _runtime_imports(path):
    """Model modules imported by `path` outside `if TYPE_CHECKING:` blocks (a type-only import has no cycle)."""
    tree = ast.parse(path.read_text())
    guards = [node for node in ast.walk(tree) if isinstance(node, ast.If) and ast.unparse(node.test) == 'TYPE_CHECKING']
    type_only = {id(n) for guard in guards for child in guard.body for n in ast.walk(child)}
    names = set()
    for node in ast.walk(tree):
        if id(node) in type_only or not isinstance(node, ast.ImportFrom) or not node.module:
            continue
        if node.module == 'flop_ros.model':
            names |= {a.name for a in node.names}
        elif node.module.startswith('flop_ros.model.'):
            names.add(node.module.split('.')[2])
    return names


def test_model_modules_import_without_cycles():
    modules = {p.stem: p for p in MODEL.glob('*.py') if p.stem != '__init__'}
    graph = {name: _runtime_imports(path) & modules.keys() for name, path in modules.items()}
    done, on_path = set(), []

    def visit(name):
        if name in on_path:
            raise AssertionError(f'import cycle: {" -> ".join(on_path[on_path.index(name):] + [name])}')
        if name in done:
            return
        on_path.append(name)
        for dep in sorted(graph[name]):
            visit(dep)
        on_path.pop()
        done.add(name)

    for name in sorted(graph):
        visit(name)
