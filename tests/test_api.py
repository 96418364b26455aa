"""The library facade: one delta type for simulate and generate, and help(tfcbf_gen)."""

from __future__ import annotations

import json
import pydoc

import numpy as np
import pytest

import cbuild

import tfcbf_gen
from tfcbf_gen import api
from tfcbf_gen.design.analysis import DeltaEstimate
from tfcbf_gen.errors import TfcbfError
from tfcbf_gen.spec.load import parse_spec

SPEC = cbuild.one_agent_spec("facade")


@pytest.fixture(scope="module")
def design():
    return api.build(parse_spec(SPEC, "facade.toml"))


def test_simulate_takes_numbers_or_estimates_alike(design):
    by_number = api.simulate(design, delta={"a": 0.25})
    by_estimate = api.simulate(design, delta={"a": DeltaEstimate("fixed", 0.25)})
    default = api.simulate(design)
    assert np.array_equal(by_number.x["a"], by_estimate.x["a"])
    assert not np.array_equal(by_number.u["a"], default.u["a"])  # 0.25 is not the spec's 0.1


def test_generate_takes_numbers(design, tmp_path):
    out = api.generate(design, tmp_path / "c", delta={"a": 0.25})
    manifest = json.loads((out / "manifest.json").read_text())
    agent = manifest["agents"][0]
    assert agent["delta"] == 0.25 and agent["delta_method"] == "given"


@pytest.mark.parametrize("delta", [{}, {"a": float("nan")}, {"a": -1.0}])
def test_a_bad_delta_is_a_clear_error(design, tmp_path, delta):
    with pytest.raises(TfcbfError, match="delta"):
        api.generate(design, tmp_path / "c", delta=delta)
    assert not (tmp_path / "c").exists()


def test_help_lists_the_library():
    text = pydoc.render_doc(tfcbf_gen, renderer=pydoc.plaintext)
    for name in ("load_spec", "build", "deltas", "simulate", "generate", "robustness"):
        assert f"{name}(" in text, name
    assert "DeltaEstimate" in text and "SpecError" in text
