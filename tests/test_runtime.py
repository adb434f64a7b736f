"""Library manners: importing pgexplore changes nothing global; ``runtime.configure`` is the
process-wide set-up, and pgexplore's programs carry their own XLA options."""

import os
import subprocess
import sys

import pytest

from pgexplore.runtime import (
    OPT_OPTION,
    SMALL_LOOP_BYTES,
    SMALL_LOOP_OPTION,
    YNN_OPTION,
    jaxlib_is_tested,
)


def _python(code: str, **env) -> str:
    """Run ``code`` in a fresh interpreter without the suite's XLA_FLAGS."""
    base = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "PGEXPLORE_HOST_DEVICES")}
    base.update(env)
    return subprocess.run([sys.executable, "-c", code], env=base, check=True, capture_output=True,
                          text=True).stdout.strip()


def test_import_leaves_xla_flags_devices_and_the_users_programs_alone():
    code = (
        "import os, jax, jax.numpy as jnp\n"
        "f = lambda x: (jnp.sin(x) * 2).sum()\n"
        "x = jnp.ones(8)\n"
        "before = jax.jit(f).lower(x).as_text(), jax.jit(f).lower(x).compile().as_text()\n"
        "flags = os.environ.get('XLA_FLAGS')\n"
        "import pgexplore\n"
        "after = jax.jit(f).lower(x).as_text(), jax.jit(f).lower(x).compile().as_text()\n"
        "print(flags == os.environ.get('XLA_FLAGS'), len(jax.devices()), before == after)\n"
    )
    assert _python(code) == "True 1 True"
    assert _python(code, XLA_FLAGS="--xla_cpu_enable_fast_math=false") == "True 1 True"


def test_import_before_jax_sets_no_flag_and_one_device():
    code = ("import os, pgexplore, jax\n"
            "print(repr(os.environ.get('XLA_FLAGS')), len(jax.devices()))\n")
    assert _python(code) == "None 1"


def test_configure_gives_one_device_per_core_and_the_small_loop_option():
    code = ("import pgexplore, jax\n"
            "flags = pgexplore.runtime.configure(host_devices=2)\n"
            "print(flags)\n"
            "print(len(jax.devices()))\n")
    flags, devices = _python(code).splitlines()
    assert devices == "2" and "--xla_force_host_platform_device_count=2" in flags.split()
    option = f"{SMALL_LOOP_OPTION}={SMALL_LOOP_BYTES}"
    assert (f"--xla_backend_extra_options={option}" in flags.split()) == jaxlib_is_tested()
    # PGEXPLORE_HOST_DEVICES still chooses the count; 1 turns the split off
    code = "import pgexplore, jax; pgexplore.runtime.configure(); print(len(jax.devices()))"
    assert _python(code, PGEXPLORE_HOST_DEVICES="1") == "1"
    assert _python(code, PGEXPLORE_HOST_DEVICES="3") == "3"


def test_configure_never_overrides_the_users_flags():
    if not jaxlib_is_tested():
        pytest.skip("the small-loop option is set only on tested jaxlib releases")
    code = "import pgexplore; print(pgexplore.runtime.configure(host_devices=2))"
    mine = "--xla_backend_extra_options=xla_cpu_disable_loop_unrolling"
    flags = _python(code, XLA_FLAGS=mine).split()
    assert f"{mine},{SMALL_LOOP_OPTION}={SMALL_LOOP_BYTES}" in flags
    mine = f"--xla_backend_extra_options={SMALL_LOOP_OPTION}=0 --xla_force_host_platform_device_count=3"
    assert _python(code, XLA_FLAGS=mine) == mine


def test_configure_after_jax_started_is_an_error_naming_the_fix():
    code = ("import jax, pgexplore\n"
            "jax.devices()\n"
            "try:\n"
            "    pgexplore.runtime.configure()\n"
            "except pgexplore.runtime.ConfigureError as e:\n"
            "    print('refused:', e)\n")
    out = _python(code)
    assert out.startswith("refused:") and "before JAX starts its backends" in out


def test_pgexplore_works_with_the_same_numbers_when_jax_was_used_first():
    code = ("import json, sys, jax, jax.numpy as jnp\n"
            "{first}\n"
            "from pgexplore.algorithms import RunConfig, run\n"
            "_, st, c = run(RunConfig(mdp='crossroads:depth=4', sampling='uniform', runs=3, "
            "episodes=100, checkpoint_every=100))\n"
            "print(json.dumps([c['error'][:, -1].tolist(), st.own.theta.sum().item()]))\n")
    used_first = _python(code.format(first="jnp.ones(3).sum().block_until_ready()"))
    fresh = _python(code.format(first=""))
    assert used_first == fresh


def test_program_options_leave_the_users_xla_flags_in_charge(monkeypatch):
    from pgexplore import runtime

    monkeypatch.delenv("XLA_FLAGS", raising=False)
    monkeypatch.setattr(runtime, "_has_gpu_plugin", lambda: False)
    options = runtime.program_options()
    assert options[OPT_OPTION] == 1 and (YNN_OPTION in options) == jaxlib_is_tested()
    monkeypatch.setenv("XLA_FLAGS", f"--{OPT_OPTION}=2 --{YNN_OPTION}=dot")
    assert runtime.program_options() == {}
    monkeypatch.setattr(runtime, "_has_gpu_plugin", lambda: True)
    monkeypatch.delenv("XLA_FLAGS")
    assert OPT_OPTION not in runtime.program_options()


def test_tested_jaxlib_reads_the_installed_jaxlib(monkeypatch):
    import importlib.metadata as md

    monkeypatch.setattr(md, "version", lambda name: "0.10.2")
    assert jaxlib_is_tested()
    monkeypatch.setattr(md, "version", lambda name: "0.11.0")
    assert not jaxlib_is_tested()

    def missing(name):
        raise md.PackageNotFoundError(name)

    monkeypatch.setattr(md, "version", missing)
    assert not jaxlib_is_tested()


def test_gymnasium_ids_are_registered_on_import():
    code = ("import gymnasium as gym, pgexplore\n"
            "gym.register_envs(pgexplore)\n"
            "env = gym.make('pgexplore/crossroads-v0')\n"
            "obs, _ = env.reset(seed=0)\n"
            "print(type(obs).__name__, env.action_space.n)\n")
    assert _python(code).split() == ["int", "4"]
    code = "import pgexplore.gym, gymnasium as gym; print('pgexplore/deepsea-v0' in gym.registry)"
    assert _python(code) == "True"
