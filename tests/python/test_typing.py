"""The client's public API is typed (PEP 561): the package ships ``py.typed``, and every public function and
method of the environment and evaluation modules annotates all its parameters and its return, with hints that resolve."""

from __future__ import annotations

import inspect
import tomllib
import typing
from pathlib import Path

import pytest

import softrod
from softrod import env, errors, evaluate, sb3, vector

PACKAGE = Path(softrod.__file__).parent
PYPROJECT = PACKAGE.parent / "pyproject.toml"

PUBLIC = [
    env.SoftrodEnv.__init__, env.SoftrodEnv.reset, env.SoftrodEnv.step, env.SoftrodEnv.render, env.SoftrodEnv.close,
    vector.SoftrodVectorEnv.__init__, vector.SoftrodVectorEnv.reset, vector.SoftrodVectorEnv.step,
    vector.SoftrodVectorEnv.server_info, vector.SoftrodVectorEnv.close, vector.make_vec, vector.box_from_spec,
    vector.split_envs, vector.shard_targets, vector.info_dict,
    sb3.VecEnv.__init__, sb3.VecEnv.reset, sb3.VecEnv.step_async, sb3.VecEnv.step_wait, sb3.VecEnv.close,
    sb3.VecEnv.get_attr, sb3.VecEnv.set_attr, sb3.VecEnv.env_method, sb3.VecEnv.env_is_wrapped,
    sb3.VecEnv.get_images, errors.ServerError.__init__,
    evaluate.error_key, evaluate.obs_slice, evaluate.rollout, evaluate.summary, evaluate.zero_action,
    evaluate.evaluate, evaluate.plot, evaluate.parse_config, evaluate.main,
]


def test_py_typed_is_shipped():
    """maturin ships every file of the package folders it is given (the wheel's listing: test_wheel.py)."""
    assert (PACKAGE / "py.typed").is_file()
    assert "softrod" in tomllib.loads(PYPROJECT.read_text())["tool"]["maturin"]["python-packages"]


@pytest.mark.parametrize("fn", PUBLIC, ids=lambda f: f.__qualname__)
def test_public_callables_are_fully_annotated(fn):
    hints = typing.get_type_hints(fn)  # raises if a hint names something that does not exist
    params = [p for p in inspect.signature(fn).parameters.values() if p.name != "self"]
    missing = [p.name for p in params if p.name not in hints]
    assert not missing, f"{fn.__qualname__}: parameters without a type hint: {missing}"
    assert "return" in hints, f"{fn.__qualname__} has no return annotation"
