"""House rules on size: no module of the library or the stage scripts over 400 lines, no
function body over 60 lines.

A module's lines are its physical lines; a function's body runs from its first statement
after the docstring to its last line, blank lines and comments included (signature,
decorators and docstring excluded). Methods and nested functions count on their own.
"""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MODULE_LINES = 400
BODY_LINES = 60


def sources() -> list[Path]:
    """Every Python file of the library and the stage scripts, sorted."""
    return sorted([*(ROOT / "cagetrack").rglob("*.py"), *(ROOT / "stages").rglob("*.py")])


def body_lines(node: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    """Lines of a function's body without its docstring, 0 for a docstring alone."""
    body = node.body
    if (isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant)
            and isinstance(body[0].value.value, str)):
        body = body[1:]
    return node.end_lineno - body[0].lineno + 1 if body else 0


def functions(tree: ast.AST, prefix: str = ""):
    """(qualified name, node) of every function in ``tree``, methods as ``Class.method``
    and nested functions as ``outer.inner``."""
    for node in ast.iter_child_nodes(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            name = f"{prefix}{node.name}"
            if not isinstance(node, ast.ClassDef):
                yield name, node
            yield from functions(node, f"{name}.")
        else:
            yield from functions(node, prefix)


def oversized(path: Path, name: str) -> list[str]:
    """What of the file at ``path``, named ``name`` in the messages, breaks the rules:
    ``name (n lines)`` and ``name:function (n lines)``."""
    text = path.read_text(encoding="utf-8")
    problems = []
    lines = len(text.splitlines())
    if lines > MODULE_LINES:
        problems.append(f"{name} ({lines} lines, at most {MODULE_LINES})")
    for qualname, node in functions(ast.parse(text)):
        length = body_lines(node)
        if length > BODY_LINES:
            problems.append(f"{name}:{qualname} ({length} lines of body, at most {BODY_LINES})")
    return problems


def test_modules_and_function_bodies_are_short():
    problems = [problem for path in sources()
                for problem in oversized(path, path.relative_to(ROOT).as_posix())]
    assert not problems, "over the house limits: " + "; ".join(problems)
