"""Sphinx configuration of the flatloops documentation.

    pip install ".[docs]" && sphinx-build -W -n -b html docs docs/_build/html

Warnings are errors (``-W``) and every cross-reference must resolve (``-n``, nitpicky): a renamed
function that a page or a docstring still names fails the build, which ``.ci/run`` makes.
"""

from __future__ import annotations

import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

project = "flatloops"
author = "the flatloops developers"
copyright = "2026, the flatloops developers"
release = version = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
exclude_patterns = ["_build"]
myst_enable_extensions = ["colon_fence", "dollarmath"]
myst_heading_anchors = 3

html_theme = "furo"
html_title = f"flatloops {release}"

autodoc_member_order = "bysource"
autodoc_inherit_docstrings = False  # a method without a docstring of its own is not another library's
autodoc_typehints = "description"
autodoc_typehints_description_target = "documented"
autodoc_default_options = {"members": True, "undoc-members": True, "show-inheritance": True}
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_rtype = False

nitpicky = True
#: names outside flatloops that docstrings and signatures mention; without intersphinx (the build
#: needs no network) they cannot link, and everything of flatloops' own must
nitpick_ignore_regex = [
    (r"py:.*", r"(np|numpy|mujoco|pinocchio|pin|gymnasium|pandas|rerun|casadi|crocoddyl|daqp|ray|fmpy"
               r"|pythonfmu|zmq)(\..*)?"),
    (r"py:.*", r"(collections\.abc|typing|types|pathlib|concurrent\.futures|dataclasses|enum|os|io|abc|ctypes"
               r"|time|threading|multiprocessing|subprocess|json|math)(\..*)?"),
    (r"py:.*", r".*\._[A-Za-z].*"),  # a private base class that show-inheritance names
    (r"py:obj", r"flatloops\.registry\.[KT]"),  # Registry's type variables, Generic[K, T]
    (r"py:obj", r"flatloops\.util\.reuse\.T"),  # Reuse's, Generic[T]
    (r"py:class", r"(int|float|str|bool|bytes|dict|list|tuple|set|frozenset|object|type|None|callable"
                  r"|Callable|Sequence|Mapping|Iterable|Iterator|Path|Any|NamedTuple|Exception|ValueError"
                  r"|TypeError|KeyError|RuntimeError|ArithmeticError|LookupError|ndarray|optional)"),
]

# Napoleon reads a one-line attribute comment ("#: text: more") as "type: description"; the
# comments here are prose, so napoleon handles docstrings only (setup() puts this in its place).
from types import SimpleNamespace  # noqa: E402


def _prose_attributes(app, what, name, obj, options, lines):
    from sphinx.ext.napoleon import _process_docstring

    if what in ("attribute", "data", "property"):
        return
    if what == "class":  # its Attributes section shows them; autodoc documents (and indexes) each one
        options = SimpleNamespace(no_index=True, noindex=True)
    _process_docstring(app, what, name, obj, options, lines)

# -- The API reference: every object documented once --------------------------------------------
# A public name (in flatloops.__all__ or a subpackage's __all__) is documented where the public
# imports it from (api/<subpackage>.rst); every other module is documented, without those names,
# on the private modules' pages, which this file writes at each build from the package itself (so
# no module is left out). A docstring that names a public object by the module that defines it
# (flatloops.controllers.base.Controller) links to its public page.

import importlib  # noqa: E402
import pkgutil  # noqa: E402

import flatloops  # noqa: E402

PUBLIC_PACKAGES = ("flatloops.controllers", "flatloops.models", "flatloops.plants", "flatloops.trajectories",
                   "flatloops.runner", "flatloops.method", "flatloops.envs", "flatloops.estimators",
                   "flatloops.sensing")
PUBLIC_MODULES = ("flatloops.systems", "flatloops.scenarios", "flatloops.testing", "flatloops.errors")
#: the private modules' pages, by the part of the package they document
GROUPS = {"base": "Top-level modules", "runner": "flatloops.runner", "controllers": "flatloops.controllers",
          "models": "flatloops.models", "plants": "flatloops.plants",
          "trajectories": "flatloops.trajectories", "envs": "flatloops.envs", "method": "flatloops.method",
          "parameters": "flatloops.parameters", "native": "flatloops.native", "util": "flatloops.util",
          "estimators": "flatloops.estimators", "sensing": "flatloops.sensing"}


def _public_names() -> dict[str, str]:
    """Where each public object is documented (its public path), by its defining path."""
    public = {}
    for package in PUBLIC_PACKAGES:
        module = importlib.import_module(package)
        for name in module.__all__:
            obj = getattr(module, name)
            defined = getattr(obj, "__module__", None)
            if defined and defined != package and hasattr(obj, "__qualname__"):
                public[f"{defined}.{obj.__qualname__}"] = f"{package}.{name}"
    return public


def _links() -> dict[str, str]:
    """Every name a module imports from another of flatloops (``flatloops.plants.auv.Hydrodynamics``)
    and every public object's defining path -> where the object is documented."""
    public = _public_names()
    links = dict(public)
    for name in [m.name for m in pkgutil.walk_packages(flatloops.__path__, "flatloops.")] + ["flatloops"]:
        if name == "flatloops.assets":
            continue
        module = importlib.import_module(name)
        for attr, obj in vars(module).items():
            defined, qualname = getattr(obj, "__module__", None), getattr(obj, "__qualname__", None)
            ours = isinstance(defined, str) and defined.startswith("flatloops") and qualname
            if not ours or attr.startswith("_"):
                continue
            home = f"{defined}.{qualname}"
            home = public.get(home, home)
            if f"{name}.{attr}" != home:
                links.setdefault(f"{name}.{attr}", home)
    return links


def _modules() -> list[str]:
    skip = {"flatloops.assets", *PUBLIC_PACKAGES, *PUBLIC_MODULES}
    return [m.name for m in pkgutil.walk_packages(flatloops.__path__, "flatloops.") if m.name not in skip]


def write_module_pages(app) -> None:
    public = _public_names()
    pages: dict[str, list[str]] = {key: [] for key in GROUPS}
    for name in _modules():
        parts = name.split(".")
        key = parts[1] if len(parts) > 2 or parts[1] in GROUPS else "base"
        module = importlib.import_module(name)
        mine = sorted(path.rsplit(".", 1)[1] for path in public if path.rsplit(".", 1)[0] == name)
        lines = [name, "-" * len(name), "", f".. automodule:: {name}", "   :members:"]
        if mine:
            lines.append(f"   :exclude-members: {', '.join(mine)}")
            lines += ["", "Public, documented where you import them from: "
                      + ", ".join(f":py:obj:`{name}.{m}`" for m in mine) + "."]
        del module
        pages[key] += lines + ["", ""]
    folder = Path(app.srcdir) / "api" / "modules"
    for key, lines in pages.items():
        title = GROUPS[key] + " (private modules)"
        text = "\n".join([title, "=" * len(title), "", *lines])
        path = folder / f"{key}.rst"
        if not path.exists() or path.read_text() != text:  # unchanged pages keep Sphinx's cache
            path.write_text(text)


def link_public(app, env, node, contnode):
    """A reference to a public object by the module that defines it (in full, or by a short name
    inside that module) resolves to the object's public page."""
    target = node.get("reftarget", "").lstrip("~.")
    module, cls = node.get("py:module"), node.get("py:class")
    links = app.config.flatloops_links
    candidates = [target]
    if module:
        candidates += [f"{module}.{cls}.{target}"] if cls else []
        candidates.append(f"{module}.{target}")
        defined = app.config.flatloops_defined.get(f"{module}.{cls}" if cls else "")
        if defined:  # a public class documented away from its module: names in that module
            candidates.append(f"{defined.rsplit('.', 1)[0]}.{target}")
    domain = env.get_domain("py")
    for candidate in candidates:
        for path, public_path in links.items():
            if candidate == path or candidate.startswith(path + "."):
                node["reftarget"] = public_path + candidate[len(path):]
                found = domain.resolve_xref(env, node["refdoc"], app.builder, node["reftype"],
                                            node["reftarget"], node, contnode)
                if found is not None:
                    return found
    return None


def setup(app):
    from sphinx.ext.napoleon import _process_docstring

    for listener in list(app.events.listeners["autodoc-process-docstring"]):
        if listener.handler is _process_docstring:
            app.disconnect(listener.id)
    app.connect("autodoc-process-docstring", _prose_attributes)
    app.add_config_value("flatloops_links", _links(), "env")
    app.add_config_value("flatloops_defined", {v: k for k, v in _public_names().items()}, "env")
    app.connect("builder-inited", write_module_pages)
    app.connect("missing-reference", link_public)
