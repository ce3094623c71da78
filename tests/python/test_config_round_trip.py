"""One configuration through TOML and Python: ``tests/data/controller.toml`` (non-default in
every section) given as a file, as the dict ``tomllib`` reads from it, and as keyword
arguments gives the same configuration field for field (the TOML's values exactly, the
core's defaults elsewhere) and the same controller, bit for bit, over a touch; the
configuration read back (``config()``, ``config_toml()``) builds it again. The Rust leg
(TOML -> core -> C) is ``tests/config_round_trip.rs``."""

import pathlib
import sys

import numpy as np
import pytest

import softtouch

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    tomllib = pytest.importorskip("tomli")

FIXTURE = pathlib.Path(__file__).resolve().parent.parent / "data" / "controller.toml"


def _fixture():
    with open(FIXTURE, "rb") as f:
        return tomllib.load(f)["controller"]


def _assert_contains(actual, expected, path="controller"):
    """Every value of `expected` is in `actual`, exactly."""
    if isinstance(expected, dict):
        for k, v in expected.items():
            assert k in actual, f"{path}.{k} missing"
            _assert_contains(actual[k], v, f"{path}.{k}")
    elif isinstance(expected, list) and expected and isinstance(expected[0], dict):
        assert len(actual) == len(expected), path
        for i, (a, e) in enumerate(zip(actual, expected)):
            _assert_contains(a, e, f"{path}[{i}]")
    else:
        assert actual == expected, f"{path}: {actual!r} != {expected!r}"


def _touch(c, n=4000):
    """Steps `c` against a fixed measurement sequence; returns every output."""
    rng = np.random.default_rng(0)
    out = []
    angle = np.array([30.0])
    c.reset(angle)
    for k in range(n):
        angle = angle - 0.25 * 100 * 5e-4 + rng.normal(0.0, 1e-4, 1)
        current, terms = c.step(angle, rng.normal(0.0, 0.5, 1), [0.3 - 0.25 * k * 5e-4], [-0.25])
        out.append((current[0], terms["tau_ext"][0], terms["mode"][0]))
    return out


def test_file_dict_and_keywords_give_the_same_controller(tmp_path):
    fixture = _fixture()
    from_file = softtouch.Controller.single_joint(config=FIXTURE)
    from_dict = softtouch.Controller.single_joint(config=fixture)
    from_kwargs = softtouch.Controller.single_joint(**fixture)
    config = from_file.config()
    _assert_contains(config, fixture)
    # what the fixture leaves out is the core's default
    defaults = softtouch.Controller.single_joint().config()
    assert config["drives"][0]["rotor_inertia"] == defaults["drives"][0]["rotor_inertia"]
    assert config != defaults
    assert from_dict.config() == config and from_kwargs.config() == config
    # read back, as a dict and as TOML, it builds the same configuration again
    assert softtouch.Controller.single_joint(config=config).config() == config
    again = tmp_path / "again.toml"
    again.write_text(from_file.config_toml())
    assert softtouch.Controller.single_joint(config=str(again)).config() == config
    # and the same controller, bit for bit
    reference = _touch(from_file)
    assert len({current for current, _, _ in reference}) > 100, "the outputs vary"
    for c in (from_dict, from_kwargs, softtouch.Controller.single_joint(config=str(again))):
        assert _touch(c) == reference
