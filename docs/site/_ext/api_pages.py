"""The API reference: one autodoc page per public module of the two packages (found by walking them, so a module
added or moved by a refactoring gets its page with the next build), and a docstring hook that turns the Markdown
tables and ``## Heading`` lines some docstrings hold into reST, since autodoc parses docstrings as reST."""

from __future__ import annotations

import importlib
import pkgutil
import re
from pathlib import Path
from typing import Any

PACKAGES = ("redundant_avoid_env", "agents")
#: Modules left out of the reference: command-line front ends are on the CLI pages.
SKIP = re.compile(r"(^|\.)_|\.__main__$")


def public_modules() -> list[str]:
    names: list[str] = []
    for package in PACKAGES:
        module = importlib.import_module(package)
        names.append(package)
        for info in pkgutil.walk_packages(module.__path__, prefix=package + "."):
            if not SKIP.search(info.name):
                names.append(info.name)
    return names


def pages(out: Path) -> dict[Path, str]:
    modules = public_modules()
    result = {}
    for name in modules:
        result[out / f"{name}.md"] = "\n".join([
            f"# `{name}`", "", "```{eval-rst}", f".. automodule:: {name}", "   :members:", "   :ignore-module-all:",
            "   :show-inheritance:", "```", ""])
    for package in PACKAGES:
        mine = [m for m in modules if m == package or m.startswith(package + ".")]
        toc = [f"# `{package}`", "", "```{toctree}", ":maxdepth: 1", ""] + mine + ["```", ""]
        result[out / f"index_{package}.md"] = "\n".join(toc)
    return result


_TABLE_RULE = re.compile(r"^\|?\s*:?-{3,}:?\s*(\|\s*:?-{3,}:?\s*)*\|?$")


#: A cell border: a "|" followed by an even number of "``" (so not inside an inline literal such as ``|q|``).
_BORDER = re.compile(r"\|(?=(?:(?:(?!``).)*``(?:(?!``).)*``)*(?:(?!``).)*$)")


def _cells(line: str) -> list[str]:
    return [cell.strip() for cell in _BORDER.split(line.strip().strip("|"))]


def markdown_to_rest(lines: list[str]) -> list[str]:
    """Markdown tables -> ``list-table``; ``## Heading`` -> ``rubric``; the rest unchanged."""
    out: list[str] = []
    i = 0
    while i < len(lines):
        line = lines[i]
        stripped = line.strip()
        if re.match(r"^#{2,4} ", line):  # a heading at the docstring's margin (a comment in a code block is indented)
            out += [f".. rubric:: {stripped.lstrip('#').strip()}", ""]
            i += 1
            continue
        if stripped.startswith("|") and i + 1 < len(lines) and _TABLE_RULE.match(lines[i + 1].strip()):
            indent = line[: len(line) - len(line.lstrip())]
            header = _cells(line)
            rows = []
            i += 2
            while i < len(lines) and lines[i].strip().startswith("|"):
                rows.append(_cells(lines[i]))
                i += 1
            out += [f"{indent}.. list-table::", f"{indent}   :header-rows: 1", ""]
            for row in [header, *rows]:
                row = (row + [""] * len(header))[: len(header)]
                out.append(f"{indent}   * - {row[0] or ' '}")
                out += [f"{indent}     - {cell or ' '}" for cell in row[1:]]
            out.append("")
            continue
        out.append(line)
        i += 1
    return out


def process_docstring(app: Any, what: str, name: str, obj: Any, options: Any, lines: list[str]) -> None:
    lines[:] = markdown_to_rest(lines)


def keep_napoleon_off_attributes(app: Any) -> None:
    """Napoleon reads an attribute's or constant's docstring ``"Table 1's trigger: 1.2 x ..."`` as
    ``type: description``; ours are prose, so its handler is wrapped to leave those alone."""
    from sphinx.ext.napoleon import _process_docstring

    listeners = app.events.listeners["autodoc-process-docstring"]
    for listener in list(listeners):
        if listener.handler is _process_docstring:
            listeners.remove(listener)

            def napoleon_but_not_attributes(app: Any, what: str, *args: Any) -> None:
                if what not in ("attribute", "data", "property"):
                    _process_docstring(app, what, *args)

            app.connect("autodoc-process-docstring", napoleon_but_not_attributes, priority=listener.priority)


def guard_section_remarks(app: Any, what: str, name: str, obj: Any, options: Any, lines: list[str]) -> None:
    """A section head with a remark (``Args (beyond EvalCallback's):``) as the remark, then a plain head."""
    for i, line in enumerate(lines):
        match = re.match(r"^(\s*)(Args|Attributes|Returns|Raises) \((.+)\):$", line)
        if match:
            indent, head, remark = match.groups()
            lines[i : i + 1] = [f"{indent}({remark})", "", f"{indent}{head}:"]


def _in_order(needles: list[str], haystack: list[str]) -> bool:
    remaining = iter(haystack)
    return all(any(part == other for other in remaining) for part in needles)


def resolve_short_name(app: Any, env: Any, node: Any, contnode: Any) -> Any:
    """A short name (``ControllerConfig``, ``kernels.controller_batch``) with exactly one documented object whose
    full name ends with it resolves to that object; anything else stays unresolved (and -n reports it)."""
    if node.get("refdomain") != "py":
        return None
    target = node.get("reftarget", "").lstrip("~.")
    if not target:
        return None
    objects = env.get_domain("py").objects
    matches = [full for full in objects if full == target or full.endswith("." + target)]
    if not matches and "." in target:
        # Re-exported: kernels.link_obstacle_gap is redundant_avoid_env.kernels.geometry.link_obstacle_gap, the
        # target's parts in order within the full name's, the last one equal.
        parts = target.split(".")
        matches = [full for full in objects if full.split(".")[-1] == parts[-1]
                   and _in_order(parts[:-1], full.split(".")[:-1])]
        head = parts[:-1]
        while not matches and len(head) > 1:  # moved within its package: harness.run_episodes -> engines.run_...
            head = head[:-1]
            matches = [full for full in objects if full.split(".")[-1] == parts[-1]
                       and full.startswith(".".join(head) + ".")]
    module = node.get("py:module") or ""
    while len(matches) > 1 and module:  # ambiguous: the nearest to the referring module (its package, then up)
        nearer = [full for full in matches if full.startswith(module + ".")]
        if nearer:
            matches = nearer
            break
        module = module.rpartition(".")[0]
    if len(matches) != 1:
        return None
    from sphinx.util.nodes import make_refnode

    entry = objects[matches[0]]
    return make_refnode(app.builder, node["refdoc"], entry.docname, entry.node_id, contnode, matches[0])


def numba_documenter() -> type:
    """An autodoc documenter for numba-compiled functions (``CPUDispatcher``): documented as the Python function
    they compile (its signature and docstring), so ``:func:`kernels.critical_points``` resolves."""
    from sphinx.ext.autodoc import FunctionDocumenter, ModuleDocumenter

    class NumbaFunctionDocumenter(FunctionDocumenter):
        objtype = "numbafunction"
        directivetype = "function"
        priority = FunctionDocumenter.priority + 10

        @classmethod
        def can_document_member(cls, member: Any, membername: str, isattr: bool, parent: Any) -> bool:
            return isinstance(parent, ModuleDocumenter) and callable(getattr(member, "py_func", None))

        def import_object(self, raiseerror: bool = False) -> bool:
            imported = super().import_object(raiseerror)
            if imported and callable(getattr(self.object, "py_func", None)):
                self.object = self.object.py_func
            return imported

    return NumbaFunctionDocumenter
