"""The type stubs (ibo/_ibo.pyi) describe the native module as it is: every class and
function of the stub exists, with the same public members, and vice versa."""

import ast
import pathlib

import ibo
from ibo import _ibo

STUB = pathlib.Path(ibo.__file__).with_name("_ibo.pyi")


def stub_members():
    tree = ast.parse(STUB.read_text())
    classes, functions = {}, set()
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            classes[node.name] = {
                item.name for item in node.body
                if isinstance(item, ast.FunctionDef) and not item.name.startswith("__")
            }
        elif isinstance(node, ast.FunctionDef):
            functions.add(node.name)
    return classes, functions


def test_the_stub_is_installed_with_py_typed():
    assert STUB.exists() and STUB.with_name("py.typed").exists()


def test_every_class_and_member_matches():
    classes, functions = stub_members()
    for name, members in classes.items():
        runtime = getattr(_ibo, name)
        public = {m for m in dir(runtime) if not m.startswith("_")}
        if issubclass(runtime, BaseException):
            continue
        assert members == public, f"{name}: stub {sorted(members ^ public)} differ"
    runtime_classes = {n for n in dir(_ibo) if isinstance(getattr(_ibo, n), type)}
    assert runtime_classes == set(classes), sorted(runtime_classes ^ set(classes))
    runtime_functions = {n for n in dir(_ibo) if callable(getattr(_ibo, n))} - runtime_classes
    assert runtime_functions == functions
