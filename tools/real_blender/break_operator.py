"""Break one operator in a COPY of the extension's source: its ``execute`` raises first thing.

    python3 break_operator.py <copied source dir> painanim.bake_pain

Used by run.sh for the UI test's negative control: the copy is built into a zip by
Blender's own extension builder, installed into a separate HOME, and the clicked UI
test must then fail at the Bake click.  The class is found with ``ast`` by its
``bl_idname``, so the patch does not depend on file names or line numbers; if the
operator or its ``execute`` cannot be found the script fails (the control must not
silently test an unbroken extension).  Never run it on the checkout itself.
"""

import ast
import sys
from pathlib import Path


def _bl_idname(cls: ast.ClassDef):
    for node in cls.body:
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "bl_idname"
                                                for t in node.targets):
            if isinstance(node.value, ast.Constant):
                return node.value.value
    return None


def break_operator(src: Path, idname: str) -> Path:
    """Insert a ``raise`` at the top of ``idname``'s execute; returns the patched file."""
    for path in sorted(src.rglob("*.py")):
        text = path.read_text()
        if idname not in text:
            continue
        tree = ast.parse(text)
        for cls in (n for n in ast.walk(tree) if isinstance(n, ast.ClassDef)):
            if _bl_idname(cls) != idname:
                continue
            ex = next((n for n in cls.body if isinstance(n, ast.FunctionDef) and n.name == "execute"), None)
            if ex is None:
                raise SystemExit(f"{idname}: class {cls.name} in {path} has no execute()")
            first = ex.body[0]
            if (isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant)
                    and isinstance(first.value.value, str) and len(ex.body) > 1):
                first = ex.body[1]  # keep a docstring first
            lines = text.splitlines(keepends=True)
            indent = lines[first.lineno - 1][:first.col_offset]
            lines.insert(first.lineno - 1,
                         f'{indent}raise RuntimeError("{idname} deliberately broken (negative control)")\n')
            path.write_text("".join(lines))
            ast.parse(path.read_text())
            return path
    raise SystemExit(f"no operator class with bl_idname {idname!r} under {src}")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        raise SystemExit(__doc__)
    print(break_operator(Path(sys.argv[1]), sys.argv[2]))
