"""rl-baselines3-zoo's string values (``policy_kwargs``, ``normalize``) read without ``eval``.

The zoo writes ``policy_kwargs: "dict(log_std_init=-2, net_arch=[64, 64], activation_fn=nn.ReLU)"`` and evaluates
it with Python's ``eval``. A hyperparameter file may come from elsewhere, and ``eval`` with emptied builtins is not a
sandbox (``().__class__.__base__.__subclasses__()`` reaches ``os``). So the text is parsed with ``ast`` and only
these forms are evaluated: numbers, strings, ``True`` / ``False`` / ``None``, lists, tuples, ``{...}`` and
``dict(...)`` with keyword arguments, unary minus, and a dotted name that resolves to a class or function of
``torch.nn`` or ``torch.optim`` (``nn.ReLU``, ``th.nn.Tanh``, ``torch.optim.Adam``). Anything else is a
``ValueError`` naming the parameter and what is allowed.
"""

from __future__ import annotations

import ast
from typing import Any

__all__ = ["ALLOWED_FORMS", "read_zoo_value"]

ALLOWED_FORMS = ("numbers, strings, True/False/None, lists, tuples, {...}, dict(key=value, ...), unary minus, and "
                 "torch.nn / torch.optim names such as nn.ReLU or th.optim.Adam")
#: The module aliases the zoo's strings use for torch.
TORCH_ALIASES = {"nn": ("nn",), "th": (), "torch": ()}
#: Only names under these torch submodules may be referenced.
TORCH_MODULES = ("nn", "optim")


def read_zoo_value(parameter: str, text: str) -> Any:
    """The value of the zoo string ``text`` (the value of ``parameter`` in a hyperparameter entry)."""
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as error:
        raise ValueError(f"{parameter} {text!r} is not a valid expression: {error.msg}") from None
    return _value(parameter, text, tree.body)


def _refuse(parameter: str, text: str, node: ast.AST) -> ValueError:
    form = ast.unparse(node) if hasattr(ast, "unparse") else type(node).__name__
    return ValueError(f"{parameter} {text!r}: {form!r} is not allowed; allowed: {ALLOWED_FORMS}")


def _value(parameter: str, text: str, node: ast.AST) -> Any:
    if isinstance(node, ast.Constant) and isinstance(node.value, (int, float, str, bool, type(None))):
        return node.value
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        operand = _value(parameter, text, node.operand)
        if isinstance(operand, bool) or not isinstance(operand, (int, float)):
            raise _refuse(parameter, text, node)
        return -operand if isinstance(node.op, ast.USub) else operand
    if isinstance(node, ast.List):
        return [_value(parameter, text, item) for item in node.elts]
    if isinstance(node, ast.Tuple):
        return tuple(_value(parameter, text, item) for item in node.elts)
    if isinstance(node, ast.Dict):
        if any(key is None for key in node.keys):  # a ** unpacking
            raise _refuse(parameter, text, node)
        return {_value(parameter, text, k): _value(parameter, text, v)  # type: ignore[arg-type]
                for k, v in zip(node.keys, node.values, strict=True)}
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "dict":
        if node.args or any(keyword.arg is None for keyword in node.keywords):
            raise _refuse(parameter, text, node)
        return {keyword.arg: _value(parameter, text, keyword.value) for keyword in node.keywords}
    if isinstance(node, ast.Name) and node.id in ("True", "False", "None"):
        return {"True": True, "False": False, "None": None}[node.id]
    if isinstance(node, ast.Attribute):
        return _torch_name(parameter, text, node)
    raise _refuse(parameter, text, node)


def _torch_name(parameter: str, text: str, node: ast.Attribute) -> Any:
    """``nn.ReLU`` / ``th.nn.ReLU`` / ``torch.optim.Adam``: a public class or function of an allowed submodule."""
    parts: list[str] = []
    current: ast.AST = node
    while isinstance(current, ast.Attribute):
        parts.append(current.attr)
        current = current.value
    if not isinstance(current, ast.Name) or current.id not in TORCH_ALIASES:
        raise _refuse(parameter, text, node)
    path = [*TORCH_ALIASES[current.id], *reversed(parts)]
    if len(path) != 2 or path[0] not in TORCH_MODULES or path[1].startswith("_"):
        raise _refuse(parameter, text, node)
    import importlib

    module = importlib.import_module(f"torch.{path[0]}")
    value = getattr(module, path[1], None)
    if not callable(value):
        raise ValueError(f"{parameter} {text!r}: torch.{path[0]} has no {path[1]!r}")
    return value
