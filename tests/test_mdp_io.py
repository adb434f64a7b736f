"""MDP files (JSON, npz), spec strings and the toy_text import."""

import json

import numpy as np
import pytest

from pgexplore.envs import crossroads, parse_spec
from pgexplore.errors import InvalidMDPError, MDPFileError, SpecError
from pgexplore.mdp.finite import isclose_mdp
from pgexplore.mdp.io import load_mdp, mdp_from_dict, save


def test_json_and_npz_round_trip(tmp_path):
    m = crossroads(depth=3)
    for suffix in (".json", ".npz"):
        path = save(m, tmp_path / f"m{suffix}")
        back = load_mdp(path)
        assert isclose_mdp(m, back)
        assert back.state_names == m.state_names and back.action_names == m.action_names


def test_sparse_lists_equal_dense_arrays():
    dense = {"P": [[[0.5, 0.5], [1, 0]], [[0, 1], [0, 1]]], "r": [[1, 0], [0, 2]],
             "terminal": [], "gamma": 0.5}
    sparse = {"n_states": 2, "n_actions": 2, "gamma": 0.5,
              "transitions": [[0, 0, 0, 0.25], [0, 0, 0, 0.25], [0, 0, 1, 0.5], [0, 1, 0, 1],
                              [1, 0, 1, 1], [1, 1, 1, 1]],
              "rewards": [[0, 0, 1], [1, 1, 2]]}
    assert isclose_mdp(mdp_from_dict(dense), mdp_from_dict(sparse))


@pytest.mark.parametrize(
    ("text", "error", "message"),
    [
        ("", MDPFileError, "is empty"),
        ('{"P": [[[1]]], "r": [[0]', MDPFileError, "not valid JSON"),
        ('{"P": [[[NaN]]], "r": [[0]]}', MDPFileError, "literal NaN"),
        ('{"P": [[[1]]], "r": [[Infinity]]}', MDPFileError, "literal Infinity"),
        ('{"P": [[[1]]]}', MDPFileError, "exactly one of r"),
        ('{"r": [[0]]}', MDPFileError, "exactly one of P"),
        ('{"P": [[[1]]], "r": [[0]], "colour": 1}', MDPFileError, "unknown key 'colour'"),
        ('{"P": [[["1"]]], "r": [[0]]}', MDPFileError, r"P\[0\]\[0\]\[0\] must be a number"),
        ('{"P": [[[1]], [[1, 0]]], "r": [[0]]}', MDPFileError, "not a rectangular"),
        ('{"n_states": 2, "n_actions": 1, "transitions": [[0, 0, 2, 1.0]], "rewards": []}',
         InvalidMDPError, r"transitions\[0\]: s' = 2 is out of range"),
        ('{"n_states": 0, "n_actions": 1, "transitions": [], "rewards": []}',
         InvalidMDPError, "n_states = 0"),
        ('{"P": [[[1]]], "r": [[0]], "gamma": "high"}', MDPFileError, "gamma must be a number"),
        ('[1, 2]', MDPFileError, "top level must be an object"),
    ],
)
def test_bad_json_files_are_clear_errors(tmp_path, text, error, message):
    path = tmp_path / "bad.json"
    path.write_text(text)
    with pytest.raises(error, match=message):
        load_mdp(path)


def test_npz_refuses_garbage(tmp_path):
    path = tmp_path / "bad.npz"
    path.write_bytes(b"not a zip")
    with pytest.raises(MDPFileError, match="cannot read"):
        load_mdp(path)
    np.savez(tmp_path / "obj.npz", P=np.array([[["a"]]]), r=np.zeros((1, 1)))
    with pytest.raises(MDPFileError, match="must hold numbers"):
        load_mdp(tmp_path / "obj.npz")


def test_huge_sparse_mdp_is_refused_before_allocating(tmp_path):
    """10^6 x 10 loads as successor lists (a dense P would need 74505.8 GiB); 10^8 x 10 cannot
    fit even as lists, and the refusal names both sizes."""
    path = tmp_path / "big.json"
    path.write_text(json.dumps({"n_states": 10**6, "n_actions": 10, "transitions": [],
                                "rewards": []}))
    with pytest.raises(InvalidMDPError, match="no successor for state 0, action 0"):
        load_mdp(path)
    path.write_text(json.dumps({"n_states": 10**8, "n_actions": 10, "transitions": [],
                                "rewards": []}))
    with pytest.raises(InvalidMDPError, match=r"needs at least 18\.6 GiB as successor lists"):
        load_mdp(path)


def test_spec_strings_parse_types():
    assert parse_spec("crossroads:depth=20") == ("crossroads", {"depth": 20})
    assert parse_spec("frozenlake:map=8x8,slippery=true") == (
        "frozenlake", {"map": "8x8", "slippery": True})
    assert parse_spec("multipath:lengths=2/4/8") == ("multipath", {"lengths": (2, 4, 8)})
    assert parse_spec("crossroads:layout_seed=none") == ("crossroads", {"layout_seed": None})


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("nosuch", "unknown MDP 'nosuch'"),
        ("crossroads:width=3", "unknown parameter 'width'"),
        ("crossroads:depth=abc", "depth = 'abc' is not an integer"),
        ("crossroads:depth=0", "depth = 0 is out of range"),
        ("crossroads:depth=-3", "depth = -3 is out of range"),
        ("crossroads:depth", "is not key=value"),
        ("crossroads:depth=3,depth=4", "given twice"),
        ("frozenlake:slippery=maybe", "not a boolean"),
        ("frozenlake:map=5x5", "map = '5x5'"),
        ("recycling:alpha=1.5", r"alpha = 1.5 is out of range \[0.0, 1.0\]"),
        ("recycling:beta=-0.1", "beta = -0.1 is out of range"),
        ("recycling:gamma=nan", "gamma = 'nan' must be finite"),
        ("multipath:lengths=1/2,rewards=1", "must match"),
        ("", "non-empty"),
    ],
)
def test_bad_specs_are_clear_errors(spec, message):
    with pytest.raises(SpecError, match=message):
        load_mdp(spec)


def test_gamma_override_and_missing_file(tmp_path):
    assert load_mdp("gridworld", gamma=0.5).gamma == 0.5
    with pytest.raises(MDPFileError, match="no such file"):
        load_mdp(tmp_path / "nope.json")
    other = tmp_path / "m.txt"
    other.write_text("{}")
    with pytest.raises(MDPFileError, match=r"must end in \.json or \.npz"):
        load_mdp(other)
