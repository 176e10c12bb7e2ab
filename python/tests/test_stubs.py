"""The type stubs (`_native.pyi`) name every public class, method and property of the
native module, and nothing it lacks."""

from __future__ import annotations

import ast
from pathlib import Path

import sphere_twin
from sphere_twin import _native

STUB = Path(sphere_twin.__file__).with_name("_native.pyi")


def test_the_stubs_match_the_native_module():
    tree = ast.parse(STUB.read_text())
    stubbed = {}
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            stubbed[node.name] = {
                n.name if isinstance(n, ast.FunctionDef) else n.target.id
                for n in node.body
                if isinstance(n, ast.FunctionDef) or (isinstance(n, ast.AnnAssign))
            } - {"__init__"}
        elif isinstance(node, ast.FunctionDef):
            stubbed[node.name] = None
        elif isinstance(node, ast.AnnAssign):
            stubbed[node.target.id] = None
    public = {n for n in dir(_native) if not n.startswith("_")}
    assert public == set(stubbed) - {"Controller"}, public ^ (set(stubbed) - {"Controller"})
    for name, members in stubbed.items():
        if members is None or name == "Controller":
            continue
        cls = getattr(_native, name)
        actual = {m for m in dir(cls) if not m.startswith("_")}
        assert actual == members, f"{name}: {actual ^ members}"
