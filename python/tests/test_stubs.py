"""The type stubs name exactly the package's public names."""
import ast
import pathlib

import skein

STUB = pathlib.Path(skein.__file__).with_name("__init__.pyi")


def stub_names():
    tree = ast.parse(STUB.read_text())
    names = set()
    for node in tree.body:
        if isinstance(node, (ast.ClassDef, ast.FunctionDef)):
            names.add(node.name)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names.add(node.target.id)
        elif isinstance(node, ast.Assign):
            names.update(t.id for t in node.targets if isinstance(t, ast.Name))
    return {n for n in names if not n.startswith("_")} | ({"__version__"} & names)


def module_names():
    names = {n for n in dir(skein) if not n.startswith("_") and not isinstance(getattr(skein, n), type(skein))}
    return names | {"__version__"}


def test_every_public_name_has_a_stub_and_every_stub_a_name():
    assert stub_names() == module_names()


def test_every_bound_class_and_function_has_a_docstring():
    for name in module_names() - {"__version__"}:
        obj = getattr(skein, name)
        assert obj.__doc__ and obj.__doc__.strip(), name
        if isinstance(obj, type):
            for attr, member in vars(obj).items():
                if not attr.startswith("_"):
                    assert getattr(member, "__doc__", None), f"{name}.{attr}"


def test_stubbed_class_members_exist():
    tree = ast.parse(STUB.read_text())
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            cls = getattr(skein, node.name)
            for item in node.body:
                if isinstance(item, ast.FunctionDef) and not item.name.startswith("_"):
                    assert hasattr(cls, item.name), f"{node.name}.{item.name}"
