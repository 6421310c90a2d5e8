import ast
import pathlib

MODEL = pathlib.Path(__file__).resolve().parents[2] / 'flop_ros' / 'model'


def test_model_core_imports_no_ros():
    offenders = []
    for path in MODEL.rglob('*.py'):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            offenders += [f'{path.name}: {n}' for n in names
                          if n.split('.')[0] in {'rclpy', 'std_msgs', 'geometry_msgs', 'msg_bridges'}]
    assert offenders == []
