"""Build the HTML API reference of ``jpgpe`` with pdoc; any warning fails the build.

    python -m tools.api_reference                  # docs/_api/index.html
    python -m tools.api_reference --out /tmp/api   # elsewhere

Docstrings are Google style (``Args:``, ``Returns:``) with reST roles (:func:`x`,
``code``), pdoc's ``docformat="google"``. Every warning raised while pdoc imports and
renders the package (a name in ``__all__`` that does not resolve, an annotation that does
not evaluate, an ``.. include::`` that fails, ...) is printed and the exit status is 1.

Three things pdoc cannot see by itself are set right before rendering, in this process only:
a NamedTuple's generated ``__new__`` names a module that does not exist
(``namedtuple_<Name>``), so it is pointed at its class's module; names a package exports
lazily (a module ``__getattr__``) are looked up once; and forward references inside a
third-party type alias (``optax.Updates`` is chex's recursive ``ArrayTree``) are resolved
in the module that defines the name. reST's short role form :class:`~a.b.C` is read as
:class:`a.b.C`.
"""
from __future__ import annotations

import argparse
import importlib
import pkgutil
import re
import sys
import types
import typing
import warnings
from pathlib import Path

DEFAULT_OUT = Path("docs/_api")
PACKAGE = "jpgpe"


def build(out: Path, package: str = PACKAGE) -> list[str]:
    """Render ``package`` and its submodules into ``out``; returns the warnings raised."""
    from pdoc import render

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        modules = _import_tree(package)
        _prepare(modules)
        render.configure(docformat="google", search=True, show_source=False)
        _short_roles()
        _render(_documents(modules), Path(out))
    return [f"{w.category.__name__}: {w.message} ({w.filename}:{w.lineno})" for w in caught]


def _short_roles() -> None:
    """Read reST's short form :class:`~a.b.C` as :class:`a.b.C` (pdoc would keep the ``~``)."""
    from pdoc import docstrings

    if getattr(docstrings.rst, "short_roles", False):
        return
    rst = docstrings.rst

    def rst_short_roles(contents, source_file):
        return rst(_SHORT_ROLE.sub(r"\1`", contents), source_file)

    rst_short_roles.short_roles = True
    docstrings.rst = rst_short_roles


_SHORT_ROLE = re.compile(r"(:(?:py:)?(?:mod|func|data|const|class|meth|attr|exc|obj):)`~")


def _documents(modules: list[types.ModuleType]) -> dict:
    """pdoc's document of every module, each package listing all its public submodules."""
    from pdoc import doc

    docs = {m.__name__: doc.Module(m) for m in modules}
    for name, module_doc in docs.items():
        module_doc.submodules = [d for child, d in docs.items()
                                 if child.rpartition(".")[0] == name]
    return docs


def _render(docs: dict, out: Path) -> None:
    """Write one page per module, ``index.html`` and the search index (as ``pdoc.pdoc``)."""
    from pdoc import render

    for name, module_doc in docs.items():
        page = out / f"{name.replace('.', '/')}.html"
        page.parent.mkdir(parents=True, exist_ok=True)
        page.write_text(render.html_module(module_doc, docs), encoding="utf-8")
    (out / "index.html").write_text(render.html_index(docs), encoding="utf-8")
    (out / "search.js").write_text(render.search_index(docs), encoding="utf-8")


def _import_tree(package: str) -> list[types.ModuleType]:
    """``package`` and every public submodule it contains, imported (pdoc itself would skip
    the submodules a package leaves out of its ``__all__``)."""
    root = importlib.import_module(package)
    modules = [root]
    for info in pkgutil.walk_packages(getattr(root, "__path__", []), prefix=f"{package}."):
        if not any(part.startswith("_") for part in info.name.split(".")):
            modules.append(importlib.import_module(info.name))
    return modules


def _prepare(modules: list[types.ModuleType]) -> None:
    for module in modules:
        _resolve_lazy_exports(module)
        for value in list(vars(module).values()):
            if _is_namedtuple(value) and value.__module__ == module.__name__:
                value.__new__.__module__ = value.__module__
    _anchor_forward_refs()


def _resolve_lazy_exports(module: types.ModuleType) -> None:
    """Put the ``__all__`` names a module ``__getattr__`` provides into its namespace."""
    if "__getattr__" not in vars(module):
        return
    for name in getattr(module, "__all__", ()):
        if name not in vars(module):
            setattr(module, name, getattr(module, name))


def _is_namedtuple(value) -> bool:
    return isinstance(value, type) and issubclass(value, tuple) and hasattr(value, "_fields")


def _anchor_forward_refs() -> None:
    """Give each module-less forward reference in a module-level type alias the module that
    defines the name it refers to, so it evaluates outside that module."""
    for module in list(sys.modules.values()):
        names = getattr(module, "__dict__", None)
        if not isinstance(names, dict) or module.__name__.startswith(PACKAGE):
            continue
        for value in list(names.values()):
            for ref in _forward_refs(value):
                if ref.__forward_module__ is None and ref.__forward_arg__ in names:
                    ref.__forward_module__ = module.__name__


def _forward_refs(alias, depth: int = 0):
    """The ``typing.ForwardRef`` objects among a type alias's arguments, recursively."""
    if depth > 8 or not isinstance(getattr(alias, "__args__", None), tuple):
        return
    for arg in alias.__args__:
        if isinstance(arg, typing.ForwardRef):
            yield arg
        else:
            yield from _forward_refs(arg, depth + 1)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output folder")
    parser.add_argument("--package", default=PACKAGE, help="package to document")
    args = parser.parse_args(argv)
    problems = build(args.out, args.package)
    for line in problems:
        print(line, file=sys.stderr)
    if problems:
        print(f"{len(problems)} warning(s): the reference is not clean", file=sys.stderr)
        return 1
    print(f"API reference: {args.out / 'index.html'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
