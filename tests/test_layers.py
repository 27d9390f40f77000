"""The library's import direction: a layer imports only itself and the layers below it,
and nothing in the library imports the stage scripts or the tests."""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "cagetrack"
# Lowest first; the order of the pipeline, with the shared foundations at the bottom.
LAYERS = ["errors", "io", "settings", "geom", "capture", "synth", "coords", "cage", "rig",
          "fit", "score", "track", "export", "report", "cli"]


def layer_of(module: str) -> int:
    """Layer of ``cagetrack.<part>...`` (the package itself is the bottom: __version__)."""
    parts = module.split(".")
    return -1 if len(parts) == 1 else LAYERS.index(parts[1])


def library_modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE.parent).with_suffix("")
        yield ".".join(p for p in rel.parts if p != "__init__"), path


def imports(path: Path):
    """Every module an import statement of the file names, functions' bodies included."""
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            yield node.module
            if node.module == "cagetrack":   # from cagetrack import io -> cagetrack.io
                yield from (f"cagetrack.{a.name}" for a in node.names
                            if a.name in LAYERS)


def test_every_module_is_in_a_layer():
    for module, path in library_modules():
        layer_of(module)   # raises ValueError for a module outside LAYERS


@pytest.mark.parametrize("module,path", list(library_modules()), ids=lambda x: str(x))
def test_imports_go_down(module, path):
    own = layer_of(module)
    for name in imports(path):
        assert name.split(".")[0] not in ("stages", "tests"), f"{module} imports {name}"
        if name.split(".")[0] == "cagetrack":
            assert layer_of(name) <= own, (f"{module} (layer {LAYERS[own]}) imports {name} "
                                           f"(layer {LAYERS[layer_of(name)]})")


def test_the_checker_sees_an_upward_import(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("def f():\n    from cagetrack.report.page import render_report\n")
    assert "cagetrack.report.page" in set(imports(bad))
    assert layer_of("cagetrack.report.page") > layer_of("cagetrack.geom.mesh")
