"""Safe parsing of the Python-like strings found in zoo configs and on the command line.

rl-baselines3-zoo style configs write ``policy_kwargs: "dict(net_arch=[64, 64],
activation_fn=nn.ReLU)"``.  Such strings are never evaluated: they are parsed into an
:mod:`ast` tree and only literals (numbers, strings, booleans, None, lists, tuples, dicts),
``dict(key=value, ...)`` calls, unary minus and the names of :data:`ALLOWED_NAMES` are
accepted.  Anything else (function calls, imports, arithmetic, attribute access outside the
whitelist) is a :class:`LiteralError` naming the offending piece.
"""

from __future__ import annotations

import ast
from typing import Any

import torch as th
from torch import nn


class LiteralError(ValueError):
    """A config string is not a safe literal expression."""


def _names() -> dict[str, Any]:
    """Whitelisted names: activation functions and optimisers, under their usual spellings."""
    activations = {
        "ReLU": nn.ReLU,
        "Tanh": nn.Tanh,
        "ELU": nn.ELU,
        "LeakyReLU": nn.LeakyReLU,
        "SiLU": nn.SiLU,
        "GELU": nn.GELU,
        "Sigmoid": nn.Sigmoid,
        "Softplus": nn.Softplus,
        "Identity": nn.Identity,
    }
    optimizers = {"Adam": th.optim.Adam, "AdamW": th.optim.AdamW, "RMSprop": th.optim.RMSprop,
                  "SGD": th.optim.SGD}
    names: dict[str, Any] = {}
    for key, value in activations.items():
        for prefix in ("nn.", "th.nn.", "torch.nn."):
            names[prefix + key] = value
    for key, value in optimizers.items():
        for prefix in ("th.optim.", "torch.optim."):
            names[prefix + key] = value
    return names


#: Dotted names a config string may refer to, and the objects they stand for.
ALLOWED_NAMES: dict[str, Any] = _names()
_CONSTANTS = {"True": True, "False": False, "None": None}


def _dotted(node: ast.AST) -> str | None:
    """``a.b.c`` of a Name/Attribute chain, or None for any other node."""
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if not isinstance(node, ast.Name):
        return None
    parts.append(node.id)
    return ".".join(reversed(parts))


def _convert(node: ast.AST, text: str) -> Any:
    if isinstance(node, ast.Constant):
        return node.value
    if isinstance(node, ast.List):
        return [_convert(e, text) for e in node.elts]
    if isinstance(node, ast.Tuple):
        return tuple(_convert(e, text) for e in node.elts)
    if isinstance(node, ast.Dict):
        if any(k is None for k in node.keys):
            raise LiteralError(f"'**' unpacking is not allowed in {text!r}")
        return {_convert(k, text): _convert(v, text) for k, v in zip(node.keys, node.values,
                                                                     strict=True)}
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        value = _convert(node.operand, text)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise LiteralError(f"unary sign on a non-number in {text!r}")
        return -value if isinstance(node.op, ast.USub) else value
    if isinstance(node, ast.Call):
        if not (isinstance(node.func, ast.Name) and node.func.id == "dict") or node.args:
            raise LiteralError(
                f"only dict(key=value, ...) calls are allowed, got "
                f"{ast.get_source_segment(text, node)!r} in {text!r}"
            )
        if any(kw.arg is None for kw in node.keywords):
            raise LiteralError(f"'**' unpacking is not allowed in {text!r}")
        return {kw.arg: _convert(kw.value, text) for kw in node.keywords}
    name = _dotted(node)
    if name is not None:
        if name in _CONSTANTS:
            return _CONSTANTS[name]
        if name in ALLOWED_NAMES:
            return ALLOWED_NAMES[name]
        raise LiteralError(
            f"name {name!r} is not allowed in {text!r}; allowed names: literals and "
            + ", ".join(sorted(k for k in ALLOWED_NAMES if k.startswith("nn.")))
            + ", th.optim.Adam/AdamW/RMSprop/SGD"
        )
    segment = ast.get_source_segment(text, node) or type(node).__name__
    raise LiteralError(f"{segment!r} is not a literal (in {text!r})")


def parse_literal(text: str) -> Any:
    """Parse ``text`` as a safe literal expression (see the module docstring)."""
    if not isinstance(text, str):
        raise LiteralError(f"expected a string to parse, got {text!r}")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise LiteralError(f"cannot parse {text!r}: {exc.msg}") from None
    return _convert(tree.body, text.strip())


def parse_value(text: str) -> Any:
    """A command-line value: a safe literal if it parses as one, else the string itself.

    ``"3e-4"`` -> 0.0003, ``"[64, 64]"`` -> list, ``"True"`` -> True, ``"limited"`` ->
    ``"limited"``; a string that is a forbidden expression (``"__import__('os')"``) is an
    error rather than a string, so typos of code never pass silently.
    """
    try:
        return parse_literal(text)
    except LiteralError:
        stripped = text.strip()
        if stripped.isidentifier() or not any(c in stripped for c in "()[]{}=,"):
            return text
        raise


def parse_key_values(items: list[str] | None, option: str) -> dict[str, Any]:
    """Parse ``["k:v", ...]`` (zoo's ``--env-kwargs`` / ``--hyperparams`` form)."""
    out: dict[str, Any] = {}
    for item in items or []:
        key, sep, value = item.partition(":")
        if not sep or not key.isidentifier():
            raise LiteralError(
                f"{option} expects key:value with a Python name as key, got {item!r}"
            )
        out[key] = parse_value(value)
    return out
