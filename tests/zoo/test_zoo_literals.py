"""Safe parsing of config strings: literals and whitelisted names only, never evaluation."""

from __future__ import annotations

import re

import pytest
import torch as th
from torch import nn

from sb3_mdgps.zoo.literals import LiteralError, parse_key_values, parse_literal, parse_value


def test_zoo_style_policy_kwargs_parse_to_objects():
    got = parse_literal(
        "dict(net_arch=dict(pi=[64, 64], vf=[32]), activation_fn=nn.ReLU, log_std_init=-1.5,"
        " optimizer_class=th.optim.AdamW, ortho_init=False, squash=None)"
    )
    assert got == {
        "net_arch": {"pi": [64, 64], "vf": [32]},
        "activation_fn": nn.ReLU,
        "log_std_init": -1.5,
        "optimizer_class": th.optim.AdamW,
        "ortho_init": False,
        "squash": None,
    }
    assert parse_literal("{'a': (1, 'step'), 'b': torch.nn.Tanh}") == {
        "a": (1, "step"),
        "b": nn.Tanh,
    }


@pytest.mark.parametrize(
    ("text", "piece"),
    [
        ("__import__('os').system('true')", "__import__"),
        ("open('/etc/passwd')", "open"),
        ("dict(a=os.system)", "os.system"),
        ("nn.ReLU.__subclasses__()", "__subclasses__"),
        ("1 + 2", "1 + 2"),
        ("[x for x in range(3)]", "x for x"),
        ("lambda: 0", "lambda"),
        ("dict(**{'a': 1})", "**"),
        ("-'a'", "unary sign"),
    ],
)
def test_anything_but_literals_is_refused_naming_the_piece(text, piece):
    with pytest.raises(LiteralError, match=re.escape(piece)):
        parse_literal(text)


def test_syntax_errors_are_literal_errors():
    with pytest.raises(LiteralError, match="cannot parse"):
        parse_literal("dict(a=")


def test_command_line_values_are_literals_or_plain_strings():
    assert parse_value("3e-4") == pytest.approx(3e-4)
    assert parse_value("[64, 64]") == [64, 64]
    assert parse_value("True") is True
    assert parse_value("limited") == "limited"
    assert parse_value("logs/run.csv") == "logs/run.csv"
    with pytest.raises(LiteralError):
        parse_value("print('x')")  # looks like code: never passed on as a string


def test_key_values():
    assert parse_key_values(["n_steps:256", "mode:limited", "w:-0.5"], "--x") == {
        "n_steps": 256,
        "mode": "limited",
        "w": -0.5,
    }
    assert parse_key_values(None, "--x") == {}
    for bad in ("novalue", "1a:2", ":3"):
        with pytest.raises(LiteralError, match="--x expects key:value"):
            parse_key_values([bad], "--x")
