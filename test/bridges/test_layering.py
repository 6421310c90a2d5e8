import ast
import pathlib

BRIDGES = pathlib.Path(__file__).resolve().parents[2] / 'msg_bridges'


def test_bridges_import_message_types_but_not_rclpy():
    offenders = []
    for path in BRIDGES.rglob('*.py'):
        for node in ast.walk(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else (
                [node.module] if isinstance(node, ast.ImportFrom) and node.module else [])
            offenders += [f'{path.name}: {n}' for n in names if n.split('.')[0] in {'rclpy', 'flop_ros'}]
    assert offenders == []
