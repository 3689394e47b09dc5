"""Sphinx configuration of the jaxintent docs: the concept pages (Markdown, MyST) and the
API reference (autodoc + napoleon, Google-style docstrings), as jax, optax and flax build
theirs.

Built with warnings as errors and every cross-reference checked (``-W -n``), offline: no
intersphinx, so references to other projects' types are ignored by name below, and every
``jaxintent.*`` reference must resolve. Docstring examples are run by pytest
(``--doctest-modules``), not here: ``sphinx.ext.doctest`` is deliberately not loaded.
"""

from __future__ import annotations

import importlib
import inspect
import os
import re
import sys
import typing

# The checkout itself, in case jaxintent is not installed (pip install -e ".[docs]").
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

project = "jaxintent"
author = "jaxintent contributors"
copyright = "jaxintent contributors"
release = "0.1.0"

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "myst_parser",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build"]

html_theme = "sphinx_book_theme"
html_title = "jaxintent"

# -- autodoc and napoleon ---------------------------------------------------------------

autodoc_typehints = "description"
autodoc_typehints_description_target = "documented"
autodoc_member_order = "bysource"
# The docstrings are Google style (Args:, Returns:, Raises:, Attributes:).
napoleon_google_docstring = True
napoleon_numpy_docstring = False
# Attributes: sections as :ivar: fields of their class, so that a class documented with
# :members: does not describe the same attribute twice.
napoleon_use_ivar = True

# -- cross-references -------------------------------------------------------------------

nitpicky = True
# Other projects' types, which resolve only through their intersphinx inventories (not
# fetched: the build is offline). Only these packages; every jaxintent.* reference must
# resolve.
_EXTERNAL = ("jax", "jaxlib", "numpy", "flax", "optax", "ml_collections", "mujoco",
             "matplotlib",
             # the standard library's, for the same reason (Python's own inventory)
             "typing", "collections", "pathlib")
nitpick_ignore_regex = [
    (r"py:.*", rf"({'|'.join(_EXTERNAL)})(\..*)?"),
    # pathlib.Path, as a property's string annotation names it (WorldCache.folder)
    (r"py:class", r"Path"),
]

# -- MyST (the concept pages) -----------------------------------------------------------

# Links to a heading of another page (fusion.md#from-python) resolve to the slug of
# headings down to level 3.
myst_heading_anchors = 3


# -- hooks ------------------------------------------------------------------------------

def _skip_namedtuple_fields(app, what, name, obj, skip, options):
    """NamedTuple fields are documented by their class's Attributes section; the property
    Python generates for each says only "Alias for field number N"."""
    doc = getattr(obj, "__doc__", None) or ""
    if what == "class" and doc.startswith("Alias for field number"):
        return True
    return None


def _drop_type_docstrings(app, what, name, obj, options, lines):
    """A constant has no docstring of its own: autodoc would show its type's (``tuple``'s,
    ``float``'s, ``Modality``'s). The pages describe each constant instead."""
    if what in ("data", "attribute") and not inspect.isclass(obj) and lines:
        inherited = inspect.cleandoc(type(obj).__doc__ or "")
        if inherited and "\n".join(lines).strip() == inherited.strip():
            lines.clear()


def _resolve(path: str):
    """The Python object named by the dotted ``path`` (a module, then attributes)."""
    parts = path.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        try:
            for attribute in parts[i:]:
                obj = getattr(obj, attribute)
        except AttributeError:
            return None
        return obj
    return None


def _documented_objects(app) -> dict[int, tuple[str, object]]:
    """``id(object) -> (documented name, entry)`` of every documented module, class and
    function (not data: equal constants would be one object). Kept on ``app``, not on the
    environment, which is pickled between builds (ids are per process)."""
    cache = getattr(app, "_jaxintent_documented", None)
    domain = app.env.get_domain("py")
    if cache is not None and cache[0] == len(domain.objects):
        return cache[1]
    found: dict[int, tuple[str, object]] = {}
    for name, entry in domain.objects.items():
        if entry.aliased or not name.startswith("jaxintent"):
            continue
        obj = _resolve(name)
        if inspect.ismodule(obj) or inspect.isclass(obj) or inspect.isroutine(obj):
            found.setdefault(id(obj), (name, entry))
    app._jaxintent_documented = (len(domain.objects), found)
    return found


def _defining_module(source: str) -> str | None:
    """The module whose docstring ``source`` (autodoc's "docstring of a.b.c") is in."""
    match = re.search(r"docstring of (jaxintent[\w.]*)", source)
    if match is None:
        return None
    parts = match.group(1).split(".")
    for i in range(len(parts), 0, -1):
        if ".".join(parts[:i]) in sys.modules:
            return ".".join(parts[:i])
    return None


def _resolve_alias(app, env, node, contnode):
    """Resolves a reference to a re-exported name to where that object is documented.

    The public names are the namespaces' (``jaxintent.fuse``, ``jaxintent.online.init``);
    docstrings also name objects by their defining module (``jaxintent.fusion.fuse``) or
    by another namespace that re-exports them (``jaxintent.FusionModel`` and
    ``jaxintent.reliability.FusionModel`` are one class). Both are the same Python
    object, documented once; this finds it. A reference that names no documented object
    still warns (and fails the build).
    """
    if node.get("refdomain") != "py":
        return None
    from sphinx.util.nodes import make_refnode

    target = node["reftarget"]
    module = node.get("py:module") or ""
    cls = node.get("py:class") or ""
    candidates = [target]
    if module:
        candidates = ([f"{module}.{cls}.{target}"] if cls else []) + [
            f"{module}.{target}", target]
    # A short name in a docstring is relative to the module the docstring was written in
    # (``:func:`check_quality``` in jaxintent.modality's), which autodoc records as the
    # node's source: "<file>:docstring of <defining module>.<name>".
    written_in = _defining_module(node.source or "")
    if written_in and not target.startswith("jaxintent"):
        candidates.append(f"{written_in}.{target}")
    documented = _documented_objects(app)
    for candidate in candidates:
        if not candidate.startswith("jaxintent"):
            continue
        obj = _resolve(candidate)
        if obj is None:
            continue
        if isinstance(obj, typing.TypeVar):
            # A type variable in a signature (checkpoint.load's P) has no page of its own.
            return contnode
        hit = documented.get(id(obj))
        if hit is not None:
            name, entry = hit
            return make_refnode(app.builder, node["refdoc"], entry.docname, entry.node_id,
                                contnode, name)
    return None


def _outside_links_as_files(app, doctree):
    """A concept page's Markdown link to a Markdown file outside ``docs/``
    (``../benchmarks/README.md``) becomes a link to a copy of that file, as MyST already
    makes of a link to any other file there (``../configs/kitchen.py``); the pages keep
    the relative links that work on GitHub. A link to a missing file still warns."""
    from sphinx import addnodes

    srcdir = os.path.abspath(app.srcdir)
    for node in list(doctree.findall(addnodes.pending_xref)):
        if node.get("refdomain") != "doc" or node.get("reftype") != "myst":
            continue
        target = node["reftarget"]
        if target in app.env.found_docs or not os.path.isabs(target):
            continue
        path = next((target + suffix for suffix in app.config.source_suffix
                     if os.path.isfile(target + suffix)), None)
        if path is None or os.path.commonpath([srcdir, path]) == srcdir:
            continue
        here = os.path.dirname(app.env.doc2path(app.env.docname))
        link = addnodes.download_reference(
            "", "", *node.children, refdomain=None, reftype="myst", refexplicit=True,
            refdoc=app.env.docname, reftarget=os.path.relpath(path, here))
        link["classes"] = node.get("classes", [])
        node.replace_self(link)


def setup(app):
    # Before Sphinx collects the page's downloads (priority 500), which copies the files.
    app.connect("doctree-read", _outside_links_as_files, priority=400)
    app.connect("autodoc-skip-member", _skip_namedtuple_fields)
    app.connect("autodoc-process-docstring", _drop_type_docstrings)
    app.connect("missing-reference", _resolve_alias)
