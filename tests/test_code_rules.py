"""Rules on the package's source that no import test covers: variants are chosen by type
(``isinstance`` on the config classes, or the registry), never by comparing a class name."""
import ast
import pathlib

PACKAGE = pathlib.Path(__file__).resolve().parents[1] / "drake_vs"


def _is_type_name(node: ast.AST) -> bool:
    """``type(x).__name__`` (or ``x.__class__.__name__``)."""
    if not (isinstance(node, ast.Attribute) and node.attr == "__name__"):
        return False
    inner = node.value
    return ((isinstance(inner, ast.Call) and isinstance(inner.func, ast.Name) and inner.func.id == "type")
            or (isinstance(inner, ast.Attribute) and inner.attr == "__class__"))


def type_name_comparisons(source: str) -> list[int]:
    """Line numbers of comparisons (==, !=, in, not in) with ``type(x).__name__``."""
    return [node.lineno for node in ast.walk(ast.parse(source))
            if isinstance(node, ast.Compare) and any(_is_type_name(n) for n in [node.left, *node.comparators])]


def test_no_class_name_comparisons():
    found = [f"{path.relative_to(PACKAGE.parent)}:{line}" for path in sorted(PACKAGE.rglob("*.py"))
             for line in type_name_comparisons(path.read_text(encoding="utf-8"))]
    assert found == [], f"compare types with isinstance (or the registry), not by name: {found}"


def test_the_rule_can_fail():
    src = ('if type(x).__name__ == "Broyden":\n    pass\n'
           'ok = x.__class__.__name__ in ("A", "B")\n'
           'fine = k.__name__ == tag\n')
    assert type_name_comparisons(src) == [1, 3]
