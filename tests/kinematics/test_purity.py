import ast
from pathlib import Path

import kinematics

FORBIDDEN = {"django", "celery", "plotly", "rest_framework", "pandas"}


def test_the_kinematics_core_imports_no_web_or_plotting_package():
    root = Path(kinematics.__file__).parent
    offenders = []
    for path in root.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module]
            offenders += [f"{path.name}: {n}" for n in names if n.split(".")[0] in FORBIDDEN]
    assert offenders == []
