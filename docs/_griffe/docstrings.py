"""Griffe extension for fbswarm's API reference: docstrings as the reader should see them.

1. **The extension module's docstrings, from the Rust doc comments.** ``fbswarm._core`` is
   compiled; its stub ``python/fbswarm/_core.pyi`` carries the signatures but (mostly) no
   docstrings, as pyo3 builds each ``__doc__`` from the ``///`` comments of the bindings in
   ``src/python/*.rs``. Those comments are read here statically (no import, no compiled
   module needed) and given to the stub's objects that have none, so the reference shows the
   text ``help()`` shows at run time. The parser knows what the bindings use:
   ``#[pyclass(name = "...")]`` structs and their ``#[pyo3(get)]`` fields, ``#[pymethods]
   impl`` blocks (methods, ``#[getter]``s, ``#[staticmethod]``s) and top-level
   ``#[pyfunction]``s, each with an optional ``#[pyo3(name = "...")]``.
2. **reStructuredText habits of the Python docstrings, in Markdown**: Sphinx roles
   (``:func:`minimize```) as code spans, literal blocks (``::``) as code fences, and numpy
   entries naming several parameters (``popsize, maxiter``) as one entry each (griffe would
   give all of them the first one's default). The docstrings themselves are left as written.
3. **The stub's private type alias** ``_Array`` spelled out (``NDArray[float64]``).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import griffe

_NAME = re.compile(r'\bname\s*=\s*"([^"]+)"')
_STRUCT = re.compile(r"^(?:pub(?:\([^)]*\))?\s+)?struct\s+(\w+)")
_IMPL = re.compile(r"^impl(?:<[^>]*>)?\s+(\w+)\s*\{")
_FN = re.compile(r"^(\s*)(?:pub(?:\([^)]*\))?\s+)?fn\s+(\w+)")
_FIELD = re.compile(r"^\s+(?:pub(?:\([^)]*\))?\s+)?(\w+)\s*:")
_GETTER = re.compile(r"#\[getter\((\w+)\)\]")
# Sphinx roles in the Python docstrings (``:func:`minimize```), shown as code in Markdown.
_ROLE = re.compile(r":(?:class|func|meth|attr|mod|data|exc|obj):`~?([^`]+)`")
# A numpy-style parameter entry naming several parameters: ``popsize, maxiter``.
_NAMES = re.compile(r"^(\s*)([A-Za-z_]\w*(?:, [A-Za-z_]\w*)+)\s*$")


def _doc(lines: list[str]) -> str:
    """pyo3's docstring of ``///`` lines: one leading space dropped per line."""
    return "\n".join(s[1:] if s.startswith(" ") else s for s in lines).strip()


def parse(source: str) -> tuple[dict[str, str], dict[str, str], dict[str, str]]:
    """(Rust struct -> Python class name, dotted Python name -> docstring, struct -> doc) of one
    binding file."""
    classes: dict[str, str] = {}
    docs: dict[str, str] = {}
    struct_docs: dict[str, str] = {}
    doc: list[str] = []
    attrs: list[str] = []
    pending = ""  # an attribute still open over several lines
    impl: str | None = None  # the struct of the #[pymethods] block we are in
    pyclass: str | None = None  # the struct whose fields we are reading
    for line in source.splitlines():
        s = line.strip()
        if pending:
            pending += " " + s
            if pending.count("[") <= pending.count("]"):
                attrs.append(pending)
                pending = ""
            continue
        if s.startswith("///"):
            doc.append(s[3:])
            continue
        if s.startswith("#["):
            if s.count("[") > s.count("]"):
                pending = s
            else:
                attrs.append(s)
            continue
        if s.startswith("//") or not s:
            continue
        if pyclass is not None and line.startswith("}"):
            pyclass = None
        elif pyclass is not None:
            m = _FIELD.match(line)
            if m and any(a.startswith("#[pyo3(") and "get" in a for a in attrs):
                docs[f"{classes[pyclass]}.{m.group(1)}"] = _doc(doc)
        elif impl is not None and line.startswith("}"):
            impl = None
        elif (m := _STRUCT.match(s)) and any(a.startswith("#[pyclass") for a in attrs):
            pyclass_attr = next(a for a in attrs if a.startswith("#[pyclass"))
            n = _NAME.search(pyclass_attr)
            classes[m.group(1)] = n.group(1) if n else m.group(1)
            struct_docs[m.group(1)] = _doc(doc)
            if not s.endswith(";"):
                pyclass = m.group(1)
        elif (m := _IMPL.match(s)) and "#[pymethods]" in attrs:
            impl = m.group(1)
        elif m := _FN.match(line):
            indent, name = m.groups()
            for a in attrs:
                if (g := _GETTER.search(a)) is not None:
                    name = g.group(1)
                elif a.startswith("#[pyo3(") and (n := _NAME.search(a)) is not None:
                    name = n.group(1)
            if impl is not None and indent and doc and "#[new]" not in attrs:
                docs[f"\0{impl}.{name}"] = _doc(doc)
            elif not indent and "#[pyfunction]" in attrs and doc:
                docs[name] = _doc(doc)
        doc, attrs = [], []
    return classes, docs, struct_docs


def rust_docstrings(src: Path) -> dict[str, str]:
    """Docstrings by dotted Python name (``Robot``, ``Robot.from_urdf``, ``rollout``) of every
    binding under ``src``."""
    classes: dict[str, str] = {}
    raw: dict[str, str] = {}
    for path in sorted(src.glob("*.rs")):
        c, d, sd = parse(path.read_text(encoding="utf-8"))
        classes.update(c)
        raw.update(d)
        for struct, text in sd.items():
            if text:
                raw[c[struct]] = text
    out = {}
    for key, text in raw.items():
        if key.startswith("\0"):
            struct, _, member = key[1:].partition(".")
            if struct not in classes:
                continue
            key = f"{classes[struct]}.{member}"
        out[key] = text
    return out


class FbswarmDocstrings(griffe.Extension):
    """Fill the missing docstrings of ``module`` (a stub of a pyo3 module) from the bindings
    under ``src``, then adapt every docstring of the package to Markdown (see above)."""

    def __init__(self, module: str = "fbswarm._core", src: str | None = None) -> None:
        self.module = module
        # Default: the repository's bindings, wherever the build runs from.
        self.src = Path(src) if src is not None else Path(__file__).resolve().parents[2] / "src" / "python"

    def on_package(self, *, pkg: griffe.Module, **kwargs: Any) -> None:
        prefix = self.module.split(".", 1)[0]
        if pkg.path != prefix:
            return
        docs = rust_docstrings(self.src)
        mod = pkg[self.module.split(".", 1)[1]]
        for name, text in docs.items():
            obj = mod
            try:
                for part in name.split("."):
                    obj = obj.members[part]
            except KeyError:
                continue
            if obj.is_alias or obj.docstring is not None:
                continue
            obj.docstring = griffe.Docstring(text, parent=obj)
        _aliases(mod)
        _roles(pkg)


# The stub's private type aliases, written out in the annotations a reader sees.
_ALIASES = {"_Array": "NDArray[float64]"}


def _spelled(annotation: Any) -> Any:
    if annotation is None:
        return None
    text = str(annotation)
    for alias, full in _ALIASES.items():
        text = re.sub(rf"\b{alias}\b", full, text)
    return annotation if text == str(annotation) else text


def _aliases(obj: griffe.Object) -> None:
    """The stub's private aliases spelled out in ``obj``'s annotations and its members'."""
    for member in obj.members.values():
        if member.is_alias:
            continue
        if member.is_function:
            member.returns = _spelled(member.returns)
            for param in member.parameters:
                param.annotation = _spelled(param.annotation)
        elif member.is_attribute:
            member.annotation = _spelled(member.annotation)
        if member.is_class:
            _aliases(member)


def _split_params(text: str) -> str:
    """numpy-style ``a, b`` entries of a Parameters section as one entry each, with the same
    description: griffe gives every name of such an entry the first name's default."""
    lines = text.splitlines()
    out: list[str] = []
    i = 0
    in_params = False
    while i < len(lines):
        line = lines[i]
        if line.strip() == "Parameters" and i + 1 < len(lines) and set(lines[i + 1].strip()) == {"-"}:
            in_params = True
        elif in_params and not line.strip() and (i + 1 >= len(lines) or not lines[i + 1].startswith(" ")):
            in_params = False
        m = _NAMES.match(line) if in_params else None
        if m is None:
            out.append(line)
            i += 1
            continue
        indent, names = m.groups()
        body = []
        i += 1
        while i < len(lines) and (not lines[i].strip() or len(lines[i]) - len(lines[i].lstrip()) > len(indent)):
            body.append(lines[i])
            i += 1
        for name in names.split(", "):
            out.append(indent + name)
            out.extend(body)
    return "\n".join(out)


def _literal_blocks(text: str) -> str:
    """reStructuredText literal blocks (a paragraph ending in ``::``, then an indented block)
    as Markdown code fences."""
    lines = text.splitlines()
    out: list[str] = []
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.rstrip().endswith("::") and i + 2 < len(lines) and not lines[i + 1].strip():
            indent = len(line) - len(line.lstrip())
            j = i + 2
            block: list[str] = []
            while j < len(lines) and (not lines[j].strip() or len(lines[j]) - len(lines[j].lstrip()) > indent):
                block.append(lines[j])
                j += 1
            while block and not block[-1].strip():
                block.pop()
            if block:
                cut = min(len(b) - len(b.lstrip()) for b in block if b.strip())
                head = line.rstrip()[:-2].rstrip()
                if head.strip():
                    out.append(head + ":")
                out += ["", " " * indent + "```"] + [" " * indent + b[cut:] for b in block]
                out += [" " * indent + "```", ""]
                i = j
                continue
        out.append(line)
        i += 1
    return "\n".join(out)


def _roles(obj: griffe.Object) -> None:
    """Sphinx roles as Markdown code spans, combined numpy parameters split and literal
    blocks fenced, in ``obj`` and every member it defines."""
    if obj.docstring is not None:
        obj.docstring.value = _literal_blocks(_split_params(_ROLE.sub(r"`\1`", obj.docstring.value)))
    for member in obj.members.values():
        if not member.is_alias:
            _roles(member)
