"""The run configuration after the per-method split: each method's options in its own class,
flat and table TOML files, the errors a user meets first."""

import math
import re
from dataclasses import fields

import pytest

from pgexplore.algorithms import RunConfig
from pgexplore.cli import main
from pgexplore.engine.config import all_configs, build, config_from_mapping, load_toml, to_toml
from pgexplore.engine.options import MAX_MESSAGE, Int, Num, OneOf, toml_name
from pgexplore.errors import InvalidArgumentError
from pgexplore.methods.explore.config import ExploreConfig, PcpgConfig
from pgexplore.methods.explore.schedule import explore_shape, smallest_explore_budget
from pgexplore.methods.pg.policy_gradient import PGConfig
from pgexplore.methods.value.ucbvi import UcbviConfig


def test_each_method_holds_only_its_own_options():
    pg, ex, uv = (RunConfig(algorithm=a) for a in ("pg", "explore", "ucbvi"))
    assert type(pg.options) is PGConfig and type(ex.options) is ExploreConfig
    assert type(uv.options) is UcbviConfig
    assert not hasattr(pg, "explore_steps") and not hasattr(uv, "estimator")
    assert type(RunConfig(algorithm="pcpg").options) is PcpgConfig
    # resolved() fills the method's own open choices from its preset, and only those
    res = RunConfig(algorithm="explore").resolved()
    assert (res.options.estimator, res.options.explore_counts,
            res.options.final_lambda) == ("reinforce-baseline", "cumulative", 1e-3)
    assert "explore_counts" not in repr(RunConfig(algorithm="pg").resolved())
    assert RunConfig(algorithm="explore", lambda_=0.01).resolved().options.final_lambda is None
    assert (RunConfig(algorithm="explore", preset="theory").resolved().options.estimator
            == "reinforce")


def test_flat_keys_go_to_the_method_and_other_methods_keys_are_ignored_or_refused():
    cfg = RunConfig(algorithm="pg", explore_steps=3, epsilon_greedy=0.3)  # a sweep's shared keys
    assert cfg.options == PGConfig()
    with pytest.raises(InvalidArgumentError, match=r"final_lambda = 0\.001 applies to algorithm "
                                                    r"explore, maxent, pcpg, not 'pg'; use lambda"):
        RunConfig(algorithm="pg", final_lambda=1e-3)
    # replace() keeps the options two methods share when the algorithm changes
    ex = RunConfig(algorithm="explore", step_size=0.2, explore_steps=4)
    assert ex.replace(algorithm="pg").options.step_size == 0.2
    assert ex.replace(runs=3).options.explore_steps == 4


@pytest.mark.parametrize(("text", "near"), [
    ('episodez = 3', "episodes"), ('explore_step = 3', "explore_steps"),
    ('[explroe]\nexplore_steps = 3', "explore"), ('[run]\nsede = 1', "seed"),
])
def test_a_misspelt_key_names_the_nearest_valid_one_on_one_short_line(tmp_path, text, near):
    path = tmp_path / "c.toml"
    path.write_text(text + "\n")
    with pytest.raises(InvalidArgumentError) as err:
        load_toml(path)
    message = str(err.value)
    assert f"(did you mean {near!r}?)" in message
    assert "\n" not in message and len(message) <= MAX_MESSAGE


def test_table_and_flat_files_give_the_same_config_and_to_toml_reads_back(tmp_path):
    flat = tmp_path / "flat.toml"
    flat.write_text('mdp = "crossroads:depth=4"\nalgorithm = "explore"\nruns = 3\nexplore_steps = 4\n'
                    'epsilon_greedy = 0.1\n')
    tables = tmp_path / "tables.toml"
    tables.write_text('[run]\nmdp = "crossroads:depth=4"\nalgorithm = "explore"\nruns = 3\n\n'
                      '[explore]\nexplore_steps = 4\n\n[pcpg]\nexplore_steps = 9\n')
    a, b = build(load_toml(flat)), build(load_toml(tables))
    assert a == b and a.options.explore_steps == 4
    # the run's algorithm picks its own table; a later layer (the command line) wins
    assert build(load_toml(tables), {"algorithm": "pcpg"}).options.explore_steps == 9
    assert build(load_toml(tables), config_from_mapping({"explore_steps": 2})).options.explore_steps == 2
    back = tmp_path / "back.toml"
    back.write_text(to_toml(a))
    assert build(load_toml(back)) == a
    assert re.search(r"^\[explore\]$", back.read_text(), re.M)


@pytest.mark.parametrize("algorithm", ["explore", "pcpg", "maxent"])
@pytest.mark.parametrize("episodes", [300, 600, 1000])
def test_a_budget_too_small_for_the_default_schedule_names_what_works(algorithm, episodes):
    with pytest.raises(InvalidArgumentError) as err:
        explore_shape(episodes, 10, 0.5, 50, 32)
    message = str(err.value)
    assert len(message) <= MAX_MESSAGE
    need = int(re.search(r"--episodes (\d+)", message).group(1))
    assert need == smallest_explore_budget(10, 0.5, 50)
    explore_shape(need, 10, 0.5, 50, 32)
    with pytest.raises(InvalidArgumentError):
        explore_shape(need - 1, 10, 0.5, 50, 32)
    d = int(re.search(r"--estimate-episodes (\d+)", message).group(1))
    n = int(re.search(r"--explore-steps (\d+)", message).group(1))
    explore_shape(episodes, 10, 0.5, d, 32)   # each suggestion works at the given budget
    explore_shape(episodes, n, 0.5, 50, 32)
    from pgexplore.algorithms import prepare

    with pytest.raises(InvalidArgumentError, match=f"use --episodes {need}"):
        prepare(RunConfig(mdp="crossroads:depth=5", algorithm=algorithm, episodes=episodes))


def test_cli_misspelt_flag_and_gradcheck_gamma(capsys):
    assert main(["run", "crossroads:depth=3", "--episodez", "3"]) == 2
    assert "--episodes" in capsys.readouterr().err
    assert main(["gradcheck", "crossroads:depth=3", "--gamma", "0.5", "--episodes", "50",
                 "--json"]) == 0
    import json

    assert json.loads(capsys.readouterr().out)["gamma"] == 0.5


def _checked_fields():
    for cls in (RunConfig, *all_configs().values()):
        for f in fields(cls):
            yield cls, f


def test_every_number_and_name_option_declares_its_range_once():
    """Each int, float or str option (bar the free-form mdp and algorithm, checked by the
    registries) carries its check in its metadata, and a value outside it is refused naming the
    key; the check is the field's, not a method's __post_init__."""
    free = {"mdp", "algorithm", "options"}
    for cls, f in _checked_fields():
        if f.name in free or f.type in ("bool", "bool | None"):
            continue
        check = f.metadata.get("check")
        assert check is not None, f"{cls.__name__}.{f.name} declares no range"
        if isinstance(check, OneOf):
            bad = "no-such-choice"
        elif isinstance(check, Int):
            bad = check.low - 1
        else:
            bad = (check.lo - (0 if check.lo_open else 1) if check.lo is not None
                   else math.nan)
        with pytest.raises(InvalidArgumentError, match=re.escape(toml_name(f.name)) + " = "):
            cls(**{f.name: bad}) if cls is not RunConfig else RunConfig(**{f.name: bad})


@pytest.mark.parametrize("check, good, bad, text", [
    (Num(0, 1), [0, 0.5, 1], [-1e-9, 1.0000001, math.inf, True, "1"], "out of range [0, 1]"),
    (Num(0, 1, lo_open=True, hi_open=True), [1e-9, 0.999], [0, 1], "out of range (0, 1)"),
    (Num(0, lo_open=True, finite=False), [1e-9, math.inf], [0, -math.inf, math.nan], ""),
    (Int(2), [2, 10**9], [1, 2.0, True, None], "must be an integer >= 2"),
    (OneOf(("a", "b")), ["a", "b"], ["c", None, 1], "must be one of a, b"),
])
def test_declared_checks_take_and_refuse_what_they_say(check, good, bad, text):
    for value in good:
        check("k", value)
    for value in bad:
        with pytest.raises(InvalidArgumentError, match=r"^k = "):
            check("k", value)
    if text:
        with pytest.raises(InvalidArgumentError, match=re.escape(text)):
            check("k", bad[0])


def test_no_config_inherits_more_than_one_level_deep():
    """Each method's config derives from its bases directly (Algorithm 5's three compose
    ``ExploreOptions`` with ``PGConfig``), and every base derives from nothing."""
    for name, cls in all_configs().items():
        for base in set(cls.__bases__) - {object}:
            assert base.__bases__ == (object,), (name, base.__name__, base.__bases__)
