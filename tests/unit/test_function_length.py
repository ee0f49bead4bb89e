"""No function of the services and of the shared package is over
60 lines, unless a comment on its ``def`` line (or the line above) says why."""

import ast
from pathlib import Path

ROOT = Path(__file__).parents[2]
PACKAGES = ("services", "shared")
MAX_LINES = 60


def long_functions() -> list[str]:
    found = []
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            lines = path.read_text().splitlines()
            for node in ast.walk(ast.parse("\n".join(lines))):
                if not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                    continue
                assert node.end_lineno is not None  # set by ast.parse
                length = node.end_lineno - node.lineno + 1
                said_why = "#" in lines[node.lineno - 1] or lines[node.lineno - 2].strip().startswith("#")
                if length > MAX_LINES and not said_why:
                    found.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name} ({length} lines)")
    return found


def test_no_long_function_without_a_reason():
    assert long_functions() == []
