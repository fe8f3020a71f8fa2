"""An MJCF file as PyBullet's ``loadMJCF`` can read it: defaults written out on every element.

PyBullet's MJCF loader reads only a part of the format: it does not apply ``<default>`` classes (a joint or
geom whose ``type`` comes from a default is refused: "expected 'type' attribute for joint", "geom requires
type"), does not know ``<freejoint/>``, and does not use MuJoCo's implicit defaults (a joint is a hinge, a geom
a sphere). :func:`flatten_mjcf` writes a copy of the file in which every element of the body tree and of the
actuator section carries the attributes of its default class chain (MuJoCo's rules: the element's ``class``,
else the nearest ``childclass`` of its bodies, else the top-level default; a nested class inherits from its
parent; attributes given on the element win), ``<freejoint/>`` is ``<joint type="free"/>`` (which takes no
defaults, as in MuJoCo), the implicit types are explicit, and relative mesh and texture paths are absolute
(the copy lives elsewhere). The body tree, names and numbers are otherwise untouched: what MuJoCo compiles
from the copy is what it compiles from the file (``tests/test_fresh_quadrupeds.py`` compares the two).
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET

#: MuJoCo's implicit ``type`` of the elements that have one.
_IMPLICIT_TYPE = {"joint": "hinge", "geom": "sphere"}


def _classes(default: ET.Element, parent: dict[str, dict[str, str]], out: dict) -> None:
    """Fill ``out[class name] = {tag: {attribute: value}}`` from a ``<default>`` element and its nested ones."""
    name = default.get("class", "main")
    own = {tag: dict(attrs) for tag, attrs in parent.items()}
    for child in default:
        if child.tag != "default":
            own[child.tag] = {**own.get(child.tag, {}), **child.attrib}
    out[name] = own
    for child in default:
        if child.tag == "default":
            _classes(child, own, out)


def _apply(element: ET.Element, classes: dict, inherited: str) -> None:
    """Write the default attributes on ``element`` and, recursively, its children (``inherited``: the class
    an element without its own takes: the nearest ``childclass``, else ``main``)."""
    if element.tag == "freejoint":  # takes no defaults in MuJoCo
        element.tag = "joint"
        element.set("type", "free")
        element.attrib.pop("class", None)
    elif element.tag == "body":
        inherited = element.attrib.pop("childclass", inherited)
    else:
        cls = element.attrib.pop("class", inherited)
        defaults = classes.get(cls, classes.get("main", {})).get(element.tag, {})
        for key, value in defaults.items():
            element.attrib.setdefault(key, value)
        if element.tag in _IMPLICIT_TYPE:
            element.attrib.setdefault("type", _IMPLICIT_TYPE[element.tag])
    for child in element:
        _apply(child, classes, inherited)


def _absolute_files(root: ET.Element, here: str) -> None:
    """Turn the relative ``file`` attributes of the assets absolute (against the compiler's ``meshdir`` /
    ``texturedir`` / ``assetdir``, themselves relative to the file's folder ``here``)."""
    compiler = root.find("compiler")
    dirs = {k: (compiler.get(k, "") if compiler is not None else "") for k in ("meshdir", "texturedir", "assetdir")}
    for element in root.iter():
        f = element.get("file")
        if not f or os.path.isabs(f):
            continue
        sub = dirs["meshdir"] if element.tag in ("mesh", "hfield", "skin") else (
            dirs["texturedir"] if element.tag == "texture" else "")
        element.set("file", os.path.normpath(os.path.join(here, sub or dirs["assetdir"], f)))
    if compiler is not None:
        for k in dirs:
            compiler.attrib.pop(k, None)


def flatten_mjcf(path: str, out: str) -> str:
    """Write ``path`` (an MJCF file) to ``out`` with its defaults written out (module docstring) -> ``out``.
    Raises ``xml.etree.ElementTree.ParseError`` for a file that is not XML."""
    tree = ET.parse(path)
    root = tree.getroot()
    classes: dict = {"main": {}}
    for default in root.findall("default"):
        _classes(default, classes.get("main", {}), classes)
        root.remove(default)
    for section in ("worldbody", "actuator"):
        for element in root.findall(section):
            for child in element:
                _apply(child, classes, "main")
    _absolute_files(root, os.path.dirname(os.path.abspath(path)))
    tree.write(out)
    return out
