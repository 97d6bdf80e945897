"""The type stubs and the documented API name what the module has."""

import ast
import inspect

import routh
from conftest import ROOT


def stub_names():
    tree = ast.parse((ROOT / "python" / "routh" / "_routh.pyi").read_text())
    functions = {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
    (model,) = [n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == "Model"]
    members = {n.name for n in model.body if isinstance(n, ast.FunctionDef)}
    return functions, members


def test_the_native_stub_matches_the_module():
    functions, members = stub_names()
    native = routh._routh
    assert functions == {n for n in dir(native) if not n.startswith("_") and callable(getattr(native, n)) and n != "Model"}
    assert members == {n for n in dir(native.Model) if not n.startswith("_")}


def test_every_public_name_is_documented():
    for name in routh.__all__:
        assert getattr(routh, name).__doc__, name
    for name, member in inspect.getmembers(routh.Model):
        if not name.startswith("_"):
            assert member.__doc__, f"Model.{name}"
