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
# Modules exempt for now, each with why; an entry that no longer needs it fails.
ALLOWED = {
    # Its main (76 lines) is left to the rework of the report stage under way.
    "stages/report.py",
}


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
                if (name := path.relative_to(ROOT).as_posix()) not in ALLOWED
                for problem in oversized(path, name)]
    assert not problems, "over the house limits: " + "; ".join(problems)


def test_every_allowed_module_still_needs_it():
    stale = [name for name in sorted(ALLOWED)
             if (ROOT / name).is_file() and not oversized(ROOT / name, name)]
    gone = [name for name in sorted(ALLOWED) if not (ROOT / name).is_file()]
    assert not stale, f"within the limits now, remove from ALLOWED: {', '.join(stale)}"
    assert not gone, f"no such file, remove from ALLOWED: {', '.join(gone)}"


def test_the_checker_measures_bodies_without_their_docstrings(tmp_path):
    def block(indent, count):
        return "".join(f"{' ' * indent}x{i} = {i}\n" for i in range(count))

    path = tmp_path / "big.py"
    path.write_text(
        '"""A module."""\n\n\n'
        f'def at_limit():\n    """Docstring,\n\n    not counted."""\n{block(4, BODY_LINES)}\n\n'
        f"class Box:\n    def over(self):\n{block(8, BODY_LINES + 1)}\n"
        f"def outer():\n    def inner():\n{block(8, BODY_LINES)}\n    return inner\n")
    assert oversized(path, "big.py") == [
        f"big.py:Box.over ({BODY_LINES + 1} lines of body, at most {BODY_LINES})",
        f"big.py:outer ({BODY_LINES + 3} lines of body, at most {BODY_LINES})",
    ]
    path.write_text("x = 1\n" * (MODULE_LINES + 1))
    assert oversized(path, "big.py") == [f"big.py ({MODULE_LINES + 1} lines, at most "
                                         f"{MODULE_LINES})"]
