"""Process set-up of ``pgexplore._runtime``: the XLA flags it adds and the ones it leaves."""

import os
import subprocess
import sys

from pgexplore._runtime import SMALL_LOOP_BYTES, SMALL_LOOP_OPTION, YNN_FLAG, jaxlib_is_tested


def _flags_after_import(xla_flags: str) -> str:
    env = {**os.environ, "XLA_FLAGS": xla_flags, "PGEXPLORE_HOST_DEVICES": "2"}
    code = "import os, pgexplore; print(os.environ['XLA_FLAGS'])"
    return subprocess.run([sys.executable, "-c", code], env=env, check=True, capture_output=True,
                          text=True).stdout.strip()


def test_the_ynn_flag_is_added_only_where_tested_and_never_over_the_users():
    flags = _flags_after_import("").split()
    assert (f"{YNN_FLAG}=" in flags) == jaxlib_is_tested()
    assert "--xla_force_host_platform_device_count=2" in flags
    mine = f"{YNN_FLAG}=dot"
    flags = _flags_after_import(mine).split()
    assert flags.count(mine) == 1 and f"{YNN_FLAG}=" not in flags


def test_the_small_loop_option_joins_the_users_backend_options_and_never_overrides_them():
    option = f"{SMALL_LOOP_OPTION}={SMALL_LOOP_BYTES}"
    flags = _flags_after_import("").split()
    assert (f"--xla_backend_extra_options={option}" in flags) == jaxlib_is_tested()
    if not jaxlib_is_tested():
        return
    flags = _flags_after_import("--xla_backend_extra_options=xla_cpu_disable_loop_unrolling").split()
    assert f"--xla_backend_extra_options=xla_cpu_disable_loop_unrolling,{option}" in flags
    assert sum(f.startswith("--xla_backend_extra_options") for f in flags) == 1
    mine = f"--xla_backend_extra_options={SMALL_LOOP_OPTION}=0"
    assert _flags_after_import(mine).split().count(mine) == 1
    assert option not in _flags_after_import(mine)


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


def test_no_flag_to_add_leaves_xla_flags_unset():
    """A GPU build (no opt-level flag) with a jaxlib the YNN flag was not tested on and one
    host device: nothing to add, and no KeyError on the unset XLA_FLAGS (there was one)."""
    code = (
        "import importlib.util, os, sys\n"
        "spec = importlib.util.spec_from_file_location('rt', sys.argv[1])\n"
        "rt = importlib.util.module_from_spec(spec); spec.loader.exec_module(rt)\n"
        "rt._has_gpu_plugin = lambda: True\n"
        "rt.jaxlib_is_tested = lambda: False\n"
        "rt.configure_host_devices()\n"
        "print(repr(os.environ.get('XLA_FLAGS')))\n"
    )
    import pgexplore._runtime as rt

    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    env["PGEXPLORE_HOST_DEVICES"] = "1"
    out = subprocess.run([sys.executable, "-c", code, rt.__file__], env=env, check=True,
                         capture_output=True, text=True).stdout.strip()
    assert out == "None"
