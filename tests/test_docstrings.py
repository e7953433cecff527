"""Every package's docstring lists its modules, one bulleted line each.

A reader opens ``rig/<layer>/__init__.py`` to find where a thing lives; a module
missing from that list is one nobody finds. The tree is read from the files
(nothing imported), so a module added or moved without updating its package's
docstring fails here.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

RIG = Path(__file__).resolve().parent.parent / "rig"
PACKAGES = sorted(p.parent for p in RIG.rglob("__init__.py") if "__pycache__" not in p.parts)


def modules_of(package: Path) -> list[str]:
    """The package's public modules and subpackages (``_private`` ones left out)."""
    names = [p.stem for p in package.glob("*.py") if not p.stem.startswith("_")]
    names += [p.name for p in package.iterdir()
              if p.is_dir() and (p / "__init__.py").is_file() and not p.name.startswith("_")]
    return sorted(names)


def bullet_lines(doc: str) -> list[str]:
    """The docstring's list items, each with its continuation lines joined."""
    items: list[str] = []
    for line in doc.splitlines():
        s = line.strip()
        if s.startswith(("* ", "- ")):
            items.append(s)
        elif items and s and line.startswith((" ", "\t")):
            items[-1] += " " + s
        elif not s:
            items.append("")
    return [i for i in items if i]


def listed(name: str, items: list[str]) -> bool:
    """Whether a bullet's head (before its " - " or ": ") names the module.

    As ``:mod:`.name```, ``:mod:`~rig.x.name```, ````name```` or ``name/``; a
    mention in a bullet's description does not count.
    """
    word = re.compile(rf"(?:[.`~]|^[*-] ){re.escape(name)}(?![\w])")
    return any(word.search(re.split(r" - |: | — ", i[2:], maxsplit=1)[0].join(["* ", ""]))
               for i in items)


def test_the_packages_are_found():
    # a guard on the scan itself: the layers of docs/api.md's module map are packages
    names = {p.relative_to(RIG).as_posix() for p in PACKAGES}
    assert {"model", "analysis", "theory", "io", "engines", "identify", "workflows", "output",
            "cli"} <= names


def test_listed_accepts_the_forms_used_and_rejects_a_mention_in_passing():
    items = bullet_lines("x\n\n* :mod:`.api` - the API;\n* ``twitch`` - a command\n"
                         "* :mod:`~rig.a.b.scene`: the\n  scene, see options\n")
    assert all(listed(n, items) for n in ("api", "twitch", "scene"))
    assert not listed("options", items)       # named in a continuation, not listed
    assert not listed("ap", items)


@pytest.mark.parametrize("package", PACKAGES, ids=lambda p: p.relative_to(RIG.parent).as_posix())
def test_package_docstring_lists_every_module(package):
    doc = ast.get_docstring(ast.parse((package / "__init__.py").read_text(encoding="utf-8"))) or ""
    items = bullet_lines(doc)
    missing = [m for m in modules_of(package) if not listed(m, items)]
    assert not missing, (f"{package.relative_to(RIG.parent)}/__init__.py's docstring does not "
                         f"list {', '.join(missing)}: add one bullet per module "
                         "('* :mod:`.name` - what it does')")


# --------------------------------------------------------------------------- references (docs/_ext)

@pytest.fixture(scope="module")
def rig_docs():
    """docs/_ext/rig_docs.py, the Sphinx extension whose resolver nitpicky relies on."""
    pytest.importorskip("sphinx")
    import importlib.util
    path = RIG.parent / "docs" / "_ext" / "rig_docs.py"
    spec = importlib.util.spec_from_file_location("rig_docs_under_test", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_a_reference_resolves_only_to_what_exists(rig_docs):
    exists = rig_docs._exists
    assert exists("rig.analysis.fitting.fit_second_order")       # a function, no page
    assert exists("rig.engines.base.Condition.muscle")            # a dataclass field
    assert exists("rig.theory.closed_form")                       # a module
    assert not exists("rig.io.lab_nwb")                           # removed: must fail
    assert not exists("rig.engines.base.Condition.nope")
    assert not exists("rig.analysis.fitting.fit_second_order.nope")


def test_a_relative_reference_is_looked_up_from_its_docstring(rig_docs):
    from docutils import nodes
    from sphinx.addnodes import pending_xref

    def ref(target, module, source=""):
        node = pending_xref("", refdomain="py", reftarget=target, **{"py:module": module})
        node.source = source
        return node, nodes.literal(target, target)
    # autosummary puts rig.frequency_response under module "rig"; the name is rig.analysis.api's
    node, lit = ref("record_at_rest", "rig",
                    "rig/analysis/api.py:docstring of rig.analysis.api.frequency_response")
    assert rig_docs.undocumented_target(None, None, node, lit) is lit
    node, lit = ref("fitting", "rig.analysis")                    # a sibling module
    assert rig_docs.undocumented_target(None, None, node, lit) is lit
    node, lit = ref("rig.io.lab_nwb", "rig.identify")
    assert rig_docs.undocumented_target(None, None, node, lit) is None
    node, lit = ref("no_such_name", "rig", "x.py:docstring of rig.analysis.api.fit_eq8")
    assert rig_docs.undocumented_target(None, None, node, lit) is None
