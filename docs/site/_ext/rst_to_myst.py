"""The project's docstrings are Markdown with reST inline markup (````code````, ``:class:`X```); MyST wants
`` `code` `` and ``{class}`X```. Role targets are resolved to the objects' full dotted paths, so the site's
nitpicky build checks them against the API reference."""

from __future__ import annotations

import importlib
import inspect
import re

_LITERAL = re.compile(r"``(.+?)``", re.S)  # a literal may wrap onto the next line
_ROLE = re.compile(r":(?:py:)?(class|func|meth|mod|data|attr|exc|obj|const):`([^`]+)`")


def _lookup(dotted: str) -> object | None:
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj: object = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        try:
            for name in parts[cut:]:
                obj = getattr(obj, name)
        except AttributeError:
            return None
        return obj
    return None


def resolve_target(target: str, module: str) -> str:
    """Full dotted path of a role target written relative to ``module`` (``ControllerConfig``, ``.config.X``)."""
    bare = target.lstrip("~")
    package = module.split(".")[0]
    if bare.startswith("."):
        candidates = [package + bare, module + bare]
    else:
        candidates = [f"{module}.{bare}", bare, f"{package}.{bare}"]
    for candidate in candidates:
        obj = _lookup(candidate)
        if obj is None:
            continue
        if inspect.ismodule(obj):
            return obj.__name__
        if inspect.isclass(obj) or inspect.isfunction(obj):
            return f"{obj.__module__}.{obj.__qualname__}"
        return candidate  # data: where it was found
    return bare


def convert(text: str, module: str) -> str:
    """reST inline markup of a docstring written for ``module`` -> MyST Markdown."""

    def role(match: re.Match[str]) -> str:
        kind, target = match.group(1), match.group(2)
        if "<" in target:  # already "title <target>"
            return f"{{py:{kind}}}`{target}`"
        full = resolve_target(target, module)
        bare = target.lstrip("~")
        shown = bare.rsplit(".", 1)[-1] if target.startswith("~") else bare.lstrip(".")
        return f"{{py:{kind}}}`{shown} <{full}>`"

    text = _ROLE.sub(role, text)
    return _LITERAL.sub(lambda m: f"`{m.group(1)}`", text)


def sections(doc: str) -> tuple[str, dict[str, str]]:
    """Split a docstring into its intro and its ``## Heading`` sections (in order)."""
    intro, found, current, lines = "", {}, None, []
    for line in inspect.cleandoc(doc).splitlines():
        if line.startswith("## "):
            if current is None:
                intro = "\n".join(lines).strip()
            else:
                found[current] = "\n".join(lines).strip()
            current, lines = line[3:].strip(), []
        else:
            lines.append(line)
    if current is None:
        intro = "\n".join(lines).strip()
    else:
        found[current] = "\n".join(lines).strip()
    return intro, found
