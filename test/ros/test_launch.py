"""The launch file, read without launch_ros (which cannot be installed here)."""

import ast
from pathlib import Path

LAUNCH = Path(__file__).resolve().parents[2] / 'launch' / 'muscle.launch.py'


def test_launch_file_starts_the_installed_node_with_namespace_and_parameters():
    tree = ast.parse(LAUNCH.read_text())
    functions = {node.name for node in ast.walk(tree) if isinstance(node, ast.FunctionDef)}
    assert 'generate_launch_description' in functions
    calls = {ast.unparse(node.func): node for node in ast.walk(tree)
             if isinstance(node, ast.Call)}
    node = calls['Node']
    keywords = {k.arg: ast.unparse(k.value) for k in node.keywords}
    assert keywords['package'] == "'sfm_muscle'" and keywords['executable'] == "'muscle_node'"
    assert 'namespace' in keywords['namespace'] and 'params_file' in keywords['parameters']
    arguments = [ast.literal_eval(call.args[0]) for call in ast.walk(tree)
                 if isinstance(call, ast.Call) and ast.unparse(call.func)
                 == 'DeclareLaunchArgument']
    assert arguments == ['namespace', 'params_file']
