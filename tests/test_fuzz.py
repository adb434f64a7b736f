"""A fuzz suite for the input boundary: hypothesis generates specs, run options, MDP files and
TOML configs, and every case must keep the contract. Either the input is accepted, or it is
refused with a ``PgexploreError``. Through the command line that means exit 0 with strict JSON,
or exit 2 or 3 with at most 3 stderr lines, no traceback and nothing written. No other
exception, and no hang: a case is bounded by hypothesis's deadline.

CI runs ``EXAMPLES_CI`` cases for each of four properties and 20 through the command line
(260 in all). ``-m slow`` runs ``EXAMPLES_SLOW`` cases of the four together (2,400 inputs).
Hypothesis's database is off, so a run does not depend on an earlier one.
"""

import contextlib
import json
import math
import os

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pgexplore.cli import main
from pgexplore.envs.registry import REGISTRY, params_of
from pgexplore.errors import PgexploreError

EXAMPLES_CI, EXAMPLES_SLOW = 60, 600
DEADLINE_MS = 20_000

NASTY_TEXT = ["", " ", "nan", "NaN", "inf", "-inf", "1e308", "-1e308", "1e-320", "0", "-0", "-1",
              "1", "2", "3", "0.5", "0.999999999", "9" * 30, "0x10", "1_000", "true", "none",
              "[/]", "[bold]", "a/b", "../..", "\x00", "\udcff", "é", "," , "=", ":", "1/2/3",
              "0.4/0.7", "1e400", "-" * 300, "x" * 300]


def _fuzz(examples: int):
    return settings(max_examples=examples, deadline=DEADLINE_MS, database=None, derandomize=True,
                    suppress_health_check=list(HealthCheck))


value_text = st.one_of(st.sampled_from(NASTY_TEXT), st.text(max_size=12),
                       st.integers(-10**40, 10**40).map(str),
                       st.floats(allow_nan=True, allow_infinity=True).map(repr))
spec_name = st.one_of(st.sampled_from(sorted(REGISTRY)), st.text(max_size=10))


@st.composite
def specs(draw):
    name = draw(spec_name)
    keys = [p.name for p in params_of(name)] if name in REGISTRY else []
    key = st.one_of(st.sampled_from(keys), st.text(max_size=8)) if keys else st.text(max_size=8)
    items = draw(st.lists(st.tuples(key, value_text), max_size=3))
    sep = draw(st.sampled_from([",", ";", ",,"]))
    return name + (":" + sep.join(f"{k}={v}" for k, v in items) if items else "")


def _small(spec: str) -> bool:
    """Keep the accepted MDPs small, so that an accepted case stays fast: sizes over 64 are
    refused here (the factories' own caps are tested elsewhere)."""
    for part in spec.replace(";", ",").split(":", 1)[-1].split(","):
        key, _, value = part.partition("=")
        if key in ("depth", "size", "n_states", "horizon", "n_actions", "successors"):
            try:
                if abs(int(value)) > 64:
                    return False
            except ValueError:
                pass
    return True


def _accepts_or_refuses(fn, *args):
    with contextlib.suppress(PgexploreError):
        fn(*args)


def _spec_property(spec):
    from pgexplore.mdp.io import load_mdp

    if _small(spec):
        _accepts_or_refuses(load_mdp, spec)


@_fuzz(EXAMPLES_CI)
@given(specs())
def test_specs_load_or_are_refused(spec):
    _spec_property(spec)


RUN_KEYS = ["runs", "episodes", "seed", "gamma", "horizon", "sampling", "rho", "algorithm",
            "metrics_every", "checkpoint_every", "record_every", "regret", "step_size", "minibatch",
            "nstep", "bonus_scale", "prior_mass", "acts", "elsewhere", "estimator", "preset",
            "lambda_", "explore_steps", "not_a_key"]
py_values = st.one_of(st.none(), st.booleans(), st.integers(-10**30, 10**30),
                      st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=10),
                      st.sampled_from(NASTY_TEXT), st.lists(st.integers(), max_size=2))


def _config_property(kwargs):
    from pgexplore.algorithms import RunConfig

    _accepts_or_refuses(lambda: RunConfig(**kwargs))


@_fuzz(EXAMPLES_CI)
@given(st.dictionaries(st.sampled_from(RUN_KEYS), py_values, max_size=4))
def test_run_options_build_or_are_refused(kwargs):
    _config_property(kwargs)


numbers = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=64),
                    st.integers(-10**400, 10**400), st.sampled_from([0, 1, 0.5, -1, 1e308]))


@st.composite
def mdp_documents(draw):
    S, A = draw(st.integers(0, 3)), draw(st.integers(0, 3))
    row = st.lists(numbers, min_size=S, max_size=S) if draw(st.booleans()) else \
        st.lists(numbers, max_size=4)
    doc = {"P": draw(st.lists(st.lists(row, min_size=A, max_size=A), min_size=S, max_size=S)),
           "r": draw(st.lists(st.lists(numbers, min_size=A, max_size=A), min_size=S,
                              max_size=S)),
           "start": draw(st.one_of(st.none(), st.lists(numbers, max_size=4))),
           "terminal": draw(st.one_of(st.lists(st.integers(-2, 5), max_size=3), py_values)),
           "gamma": draw(st.one_of(numbers, py_values)),
           "states": draw(st.one_of(st.none(), st.lists(st.text(max_size=5), max_size=4)))}
    for key in draw(st.lists(st.sampled_from(sorted(doc)), max_size=3)):
        doc.pop(key, None)
    if draw(st.booleans()):
        doc[draw(st.text(max_size=6))] = draw(py_values)
    return doc


def _file_property(tmp_path_factory, doc):
    from pgexplore.mdp.io import load_mdp

    path = tmp_path_factory.mktemp("mdp") / "m.json"
    try:
        text = json.dumps(doc)
    except (ValueError, OverflowError):
        return
    path.write_text(text)
    _accepts_or_refuses(load_mdp, path)


@_fuzz(EXAMPLES_CI)
@given(mdp_documents())
def test_mdp_files_load_or_are_refused(tmp_path_factory, doc):
    _file_property(tmp_path_factory, doc)


@st.composite
def toml_documents(draw):
    lines = []
    for _ in range(draw(st.integers(0, 4))):
        if draw(st.integers(0, 4)) == 0:
            lines.append(f"[{draw(st.sampled_from(['run', 'pg', 'ucbvi', 'psrl', 'x', 'run.run']))}]")
        key = draw(st.sampled_from(RUN_KEYS))
        value = draw(st.one_of(st.integers(-10**20, 10**20).map(str),
                               st.floats(allow_nan=True, allow_infinity=True).map(
                                   lambda x: "nan" if math.isnan(x) else repr(x).replace(
                                       "inf", "inf")),
                               st.text(max_size=8).map(json.dumps),
                               st.sampled_from(["true", "[1, 2]", "{a = 1}", "'x'", '"[/]"'])))
        lines.append(f"{key} = {value}")
    return "\n".join(lines) + "\n"


def _toml_property(tmp_path_factory, text):
    from pgexplore.engine.config import build, load_toml

    path = tmp_path_factory.mktemp("toml") / "c.toml"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    _accepts_or_refuses(lambda: build(load_toml(path)))


@_fuzz(EXAMPLES_CI)
@given(toml_documents())
def test_toml_configs_build_or_are_refused(tmp_path_factory, text):
    _toml_property(tmp_path_factory, text)


@pytest.mark.slow
@_fuzz(EXAMPLES_SLOW)
@given(specs(), st.dictionaries(st.sampled_from(RUN_KEYS), py_values, max_size=4),
       mdp_documents(), toml_documents())
def test_the_boundary_holds_at_length(tmp_path_factory, spec, kwargs, doc, text):
    _spec_property(spec)
    _config_property(kwargs)
    _file_property(tmp_path_factory, doc)
    _toml_property(tmp_path_factory, text)


@_fuzz(20)
@given(specs())
def test_the_command_line_keeps_its_contract_on_specs(tmp_path_factory, spec):
    """``solve SPEC --json`` in-process: exit 0 with strict JSON, or 2/3 with at most 3 lines,
    no traceback, nothing written in the working directory."""
    if not _small(spec):
        return
    cwd = tmp_path_factory.mktemp("cwd")
    os.chdir(cwd)
    try:
        _cli_capture(["solve", spec, "--json", "--no-coefficients"], cwd)
    finally:
        os.chdir(os.path.dirname(__file__))


def _cli_capture(args, cwd):
    import io

    before = set(os.listdir(cwd))
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(args)
    assert code in (0, 2, 3), (args, code, err.getvalue())
    assert "Traceback" not in err.getvalue(), (args, err.getvalue())
    if code == 0:
        json.loads(out.getvalue())
    else:
        assert len(err.getvalue().strip().splitlines()) <= 3, (args, err.getvalue())
    assert set(os.listdir(cwd)) == before, args
