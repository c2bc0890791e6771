"""The hand-written stubs `smqt/_native.pyi` against the compiled module `smqt._native`.

The reference is the module itself: every public name the module exports is declared in the
stubs and every name the stubs declare exists at run time; for classes, the public methods and
properties match both ways; for every callable whose run-time signature pyo3 publishes
(`__text_signature__`), the parameter names, their order and which of them have defaults equal
the stub's. A renamed keyword, a new method without a stub, or a stub for something removed
fails here.
"""

import ast
import inspect
from pathlib import Path

import pytest

import smqt
from smqt import _native

STUB = Path(smqt.__file__).parent / "_native.pyi"


def _stub_tree():
    return ast.parse(STUB.read_text(encoding="utf-8"))


def _public(name):
    return not name.startswith("_")


def _stub_params(fn: ast.FunctionDef):
    """(names, names with defaults) of a stub function, without self/cls."""
    a = fn.args
    positional = a.posonlyargs + a.args
    names = [x.arg for x in positional] + [x.arg for x in a.kwonlyargs]
    with_default = {x.arg for x in positional[len(positional) - len(a.defaults) :]}
    with_default |= {
        x.arg for x, d in zip(a.kwonlyargs, a.kw_defaults) if d is not None
    }
    is_static = any(
        isinstance(d, ast.Name) and d.id == "staticmethod" for d in fn.decorator_list
    )
    if names and not is_static and names[0] in ("self", "cls"):
        names = names[1:]
    return names, with_default


def _runtime_params(obj):
    """(names, names with defaults) from pyo3's text signature, or None when it has none."""
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):
        return None
    params = [
        p
        for p in sig.parameters.values()
        if p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)
    ]
    if params and params[0].name in ("self", "cls", "$self", "$cls"):
        params = params[1:]
    names = [p.name.lstrip("$") for p in params]
    with_default = {p.name for p in params if p.default is not p.empty}
    return names, with_default


def _stub_classes():
    return {
        n.name: n for n in _stub_tree().body if isinstance(n, ast.ClassDef)
    }


def _stub_functions():
    return {
        n.name: n for n in _stub_tree().body if isinstance(n, ast.FunctionDef)
    }


def _stub_names():
    names = set(_stub_classes()) | set(_stub_functions())
    for n in _stub_tree().body:
        if isinstance(n, ast.AnnAssign) and isinstance(n.target, ast.Name):
            names.add(n.target.id)
    return {n for n in names if _public(n)}


def test_every_runtime_name_has_a_stub_and_back():
    runtime = {n for n in dir(_native) if _public(n)}
    stubs = _stub_names()
    # type aliases of the stub file (ArrayLike, Array, ...) are assignments, not AnnAssign, and
    # are not counted; module attributes such as `__version__` are private by name.
    assert runtime - stubs == set(), f"exported but not in _native.pyi: {sorted(runtime - stubs)}"
    assert stubs - runtime == set(), f"in _native.pyi but not exported: {sorted(stubs - runtime)}"


def _class_members(node: ast.ClassDef):
    out = {}
    for item in node.body:
        if isinstance(item, ast.FunctionDef) and _public(item.name):
            out[item.name] = item
        elif isinstance(item, ast.AnnAssign) and isinstance(item.target, ast.Name):
            if _public(item.target.id):
                out[item.target.id] = item
    return out


@pytest.mark.parametrize("name", sorted(_stub_classes()))
def test_class_members_match(name):
    cls = getattr(_native, name)
    stub = _class_members(_stub_classes()[name])
    if issubclass(cls, BaseException):
        return  # the exception classes add nothing to Exception
    runtime = {
        n for n, _ in inspect.getmembers(cls) if _public(n)
    }
    # members pyo3 adds to every class
    runtime -= {"mro"}
    missing = runtime - set(stub)
    extra = set(stub) - runtime
    assert not missing, f"{name}: members without a stub: {sorted(missing)}"
    assert not extra, f"{name}: stubs without a member: {sorted(extra)}"


def _signature_cases():
    cases = []
    for fname, fn in _stub_functions().items():
        if _public(fname):
            cases.append((fname, None, fn))
    for cname, cnode in _stub_classes().items():
        for mname, m in _class_members(cnode).items():
            if isinstance(m, ast.FunctionDef):
                is_property = any(
                    isinstance(d, ast.Name) and d.id == "property"
                    for d in m.decorator_list
                )
                if not is_property:
                    cases.append((cname, mname, m))
        init = next(
            (
                i
                for i in cnode.body
                if isinstance(i, ast.FunctionDef) and i.name in ("__init__", "__new__")
            ),
            None,
        )
        if init is not None:
            cases.append((cname, "__init__", init))
    return cases


@pytest.mark.parametrize(
    "owner,member,node",
    _signature_cases(),
    ids=lambda x: x if isinstance(x, str) else "",
)
def test_signatures_match(owner, member, node):
    obj = getattr(_native, owner)
    if member == "__init__":
        got = _runtime_params(obj)
    elif member is not None:
        got = _runtime_params(getattr(obj, member))
    else:
        got = _runtime_params(obj)
    if got is None:
        pytest.skip(f"{owner}.{member}: no run-time signature published")
    want = _stub_params(node)
    assert got[0] == want[0], f"{owner}.{member}: parameters {got[0]} at run time, {want[0]} in the stub"
    assert got[1] == want[1], f"{owner}.{member}: defaults on {sorted(got[1])} at run time, {sorted(want[1])} in the stub"


def test_the_check_can_fail():
    """The comparison sees a difference when there is one (a stub with a renamed keyword)."""
    tree = ast.parse("def allocate(model, wrench_x, moment, *, method='realtime'): ...")
    fn = tree.body[0]
    got = _runtime_params(_native.allocate)
    assert got is not None and got[0] != _stub_params(fn)[0]
