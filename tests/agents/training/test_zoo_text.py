"""The zoo's string values are read without eval: the forms the zoo uses work, code does not run."""

from __future__ import annotations

import pytest
from torch import nn, optim

from agents.training.sb3 import parse_normalize, parse_policy_kwargs
from agents.training.zoo_text import read_zoo_value


def test_the_zoo_forms_read_as_eval_would() -> None:
    text = "dict(log_std_init=-2, ortho_init=True, net_arch=dict(pi=[256, 256], vf=[64]), activation_fn=nn.ReLU)"
    assert parse_policy_kwargs(text) == {"log_std_init": -2, "ortho_init": True,
                                         "net_arch": {"pi": [256, 256], "vf": [64]}, "activation_fn": nn.ReLU}
    assert read_zoo_value("p", "dict(a=th.nn.Tanh, b=torch.optim.Adam, c=(1, -2.5), d={'k': None})") == {
        "a": nn.Tanh, "b": optim.Adam, "c": (1, -2.5), "d": {"k": None}}
    assert parse_normalize("{'norm_obs': True, 'norm_reward': False}", 0.98) == {
        "norm_obs": True, "norm_reward": False, "gamma": 0.98}


@pytest.mark.parametrize("text", [
    "().__class__.__base__.__subclasses__()",        # the classic escape from eval's emptied builtins
    "__import__('os').system('echo hacked')",
    "dict(a=open('/etc/passwd'))",
    "dict(**{'a': 1})",
    "nn.modules.activation.ReLU",                     # only nn.X / optim.X
    "nn._reduction",                                  # no private names
    "os.system",
    "dict(a=[x for x in (1, 2)])",
    "dict(a=1 + 2)",
    "lambda: 0",
])
def test_anything_else_is_refused_by_name(text: str) -> None:
    with pytest.raises(ValueError, match="policy_kwargs .* allowed|policy_kwargs .*not a valid"):
        parse_policy_kwargs(text)


def test_a_torch_name_that_does_not_exist_is_named() -> None:
    with pytest.raises(ValueError, match="torch.nn has no 'NoSuchLayer'"):
        read_zoo_value("policy_kwargs", "dict(activation_fn=nn.NoSuchLayer)")
