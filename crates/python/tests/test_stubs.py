"""The type stubs (cafm.pyi) name exactly what the module has: every class, method,
property and function, with each Python signature's parameter names, and a docstring on
every one at runtime."""

import ast
import inspect

import cafm
from conftest import REPO

STUBS = REPO / "crates" / "python" / "cafm.pyi"


def stub_tree():
    tree = ast.parse(STUBS.read_text())
    classes, functions = {}, {}
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            members = {}
            for item in node.body:
                if isinstance(item, ast.FunctionDef):
                    members[item.name] = [a.arg for a in item.args.args + item.args.kwonlyargs]
                elif isinstance(item, ast.AnnAssign):
                    members[item.target.id] = None
            classes[node.name] = members
        elif isinstance(node, ast.FunctionDef):
            functions[node.name] = [a.arg for a in node.args.args + node.args.kwonlyargs]
    return classes, functions


def public(names):
    return {n for n in names if not n.startswith("_")}


def test_stubs_name_every_class_member_and_function():
    classes, functions = stub_tree()
    runtime_classes = {n for n, v in vars(cafm).items() if isinstance(v, type)}
    assert set(classes) == runtime_classes
    runtime_functions = {n for n, v in vars(cafm).items()
                         if callable(v) and not isinstance(v, type) and not n.startswith("_")}
    assert set(functions) == runtime_functions
    for name, members in classes.items():
        cls = getattr(cafm, name)
        assert public(members) == public(vars(cls)), name
        for member in public(members):
            assert getattr(cls, member).__doc__, f"{name}.{member} has no docstring"
            params = members[member]
            attr = inspect.getattr_static(cls, member)
            if params is None or not callable(attr):
                continue
            sig = inspect.signature(getattr(cls, member))
            runtime = [p for p in sig.parameters if p != "self"]
            assert [p for p in params if p != "self"] == runtime, f"{name}.{member}"
    for name, params in functions.items():
        fn = getattr(cafm, name)
        assert fn.__doc__, name
        assert params == list(inspect.signature(fn).parameters), name
