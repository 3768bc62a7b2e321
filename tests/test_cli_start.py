"""A good first run: ``jtongue --help`` and ``--version`` load no JAX, the static table of
subcommands matches what the modules register, and a program's first compile is announced once."""

from __future__ import annotations

import argparse
import importlib
import os
import re
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import pytest

import jtongue
from jtongue.cli import _main
from jtongue.cli._main import COMMANDS, SUBCOMMAND_MODULES, build_parser, module_available

ROOT = Path(__file__).resolve().parent.parent
HEAVY = ("jax", "jaxlib", "matplotlib", "scipy", "skimage", "fitting", "data_synthetic")


def _run(*args: str, env: dict | None = None, code: str | None = None):
    command = [sys.executable, *args] if code is None else [sys.executable, "-c", code]
    return subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=120,
                          env=env, check=False)


def _imported(importtime_log: str) -> set[str]:
    """Top-level packages named in a ``-X importtime`` log."""
    names = set()
    for line in importtime_log.splitlines():
        if line.startswith("import time:") and "|" in line:
            name = line.rsplit("|", 1)[1].strip()
            if name != "package":  # the header line
                names.add(name.split(".")[0])
    return names


def test_help_imports_no_jax_and_lists_every_available_command():
    proc = _run("-X", "importtime", "-m", "jtongue", "--help")
    assert proc.returncode == 0, proc.stderr[-2000:]
    imported = _imported(proc.stderr)
    assert "jtongue" in imported  # the log is read right
    assert not imported & set(HEAVY), sorted(imported & set(HEAVY))
    listed = [m.group(1) for m in re.finditer(r"^    (\S+)", proc.stdout, re.MULTILINE)]
    available = [name for name, _, module in COMMANDS if module_available(module)]
    assert listed == available and {"fit", "mesh", "demo", "animate"} <= set(listed)


def test_version_prints_the_installed_version_without_jax():
    proc = _run("-X", "importtime", "-m", "jtongue", "--version")
    assert proc.returncode == 0, proc.stderr[-2000:]
    try:
        expected = metadata.version("jtongue")
    except metadata.PackageNotFoundError:  # pragma: no cover - a checkout without install
        expected = jtongue.__version__
    assert proc.stdout == f"jtongue {expected}\n"
    assert not _imported(proc.stderr) & set(HEAVY)


def test_import_jtongue_is_lazy_and_keeps_its_names():
    code = ("import sys, jtongue; assert 'jax' not in sys.modules; "
            "from jtongue import InputError; assert 'jax' not in sys.modules; "
            "from jtongue import ShapeParams; import jtongue.tessellate; "
            "assert callable(jtongue.tessellate) and jtongue.Mesh.__name__ == 'Mesh'; "
            "import jax; assert jax.config.jax_compilation_cache_dir; "
            "assert set(jtongue.__all__) <= set(dir(jtongue)); print('ok')")
    proc = _run(code=code)
    assert proc.returncode == 0 and proc.stdout == "ok\n", proc.stderr[-2000:]
    for name in jtongue.__all__:  # every curated name resolves, to its defining module's
        assert getattr(jtongue, name) is not None
    assert jtongue.tessellate is importlib.import_module("jtongue.tessellate").tessellate
    with pytest.raises(AttributeError, match="no attribute 'nonsense'"):
        jtongue.nonsense  # noqa: B018


def test_the_table_matches_what_each_module_registers():
    assert len({name for name, _, _ in COMMANDS}) == len(COMMANDS)
    present = [m for m in SUBCOMMAND_MODULES if module_available(m)]
    assert {"jtongue.cli._mesh", "fitting._cli", "data_synthetic._cli"} <= set(present)
    for module_name in present:
        sub = argparse.ArgumentParser().add_subparsers()
        importlib.import_module(module_name).register(sub)
        registered = {a.dest: a.help for a in sub._choices_actions}
        table = {name: help_text for name, help_text, m in COMMANDS if m == module_name}
        assert registered == table, module_name


def test_module_availability_is_read_from_disk():
    assert module_available("fitting._cli") and module_available("jtongue.cli._mesh")
    assert module_available("jtongue.model") and module_available("jtongue")
    assert not module_available("fitting._no_such_cli")
    assert not module_available("jtongue.no_such_package._x")
    assert not module_available("no_such_package_at_all._cli")


def test_a_command_loads_only_its_own_module():
    code = ("import sys; from jtongue.cli import build_parser; "
            "p = build_parser(load=['synth']); "
            "a = p.parse_args(['synth', '--out', 'x']); assert callable(a.func); "
            "print(sorted(m for m in sys.modules if m.startswith(('fitting', 'jtongue.cli.'))))")
    proc = _run(code=code)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.strip() == "['jtongue.cli._main']"
    # a stub lists the command; the full parser of every command is still one call away
    parser = build_parser()
    fit = parser.parse_args(["fit", "contour.csv"])
    assert fit.command == "fit" and callable(fit.func)
    # a module's second command loads the module, its first command comes with it
    demo = build_parser(load=["demo"]).parse_args(["demo", "--out", "x"])
    assert demo.command == "demo" and callable(demo.func)


def test_unknown_command_and_no_command_exit_2(capsys):
    with pytest.raises(SystemExit) as exc:
        _main.main(["nonsense"])
    assert exc.value.code == 2 and "invalid choice: 'nonsense'" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        _main.main([])
    assert exc.value.code == 2


_NOTICE_SCRIPT = r"""
import sys
import numpy as np
import jtongue
jtongue.configure()
from jtongue import _export
if sys.argv[1] == "cli":
    _export.show_compile_notices()
path = _export.program_path("test_programs", "tiny", [])
for _ in range(2):  # a second compile in the same process says nothing
    exe = _export.compile_exported(lambda x: (2.0 * x,), [np.ones(3)], path, what="the tiny one",
                                   seconds=1)
assert float(exe(np.ones(3))[0][0]) == 2.0
"""


def test_a_first_compile_is_announced_once_per_cache(tmp_path):
    env = {**os.environ, "JTONGUE_CACHE_DIR": str(tmp_path / "cache")}
    env.pop("JAX_COMPILATION_CACHE_DIR", None)
    notice = "jtongue: compiling the tiny one (once per machine, ~1 s)...\n"
    cold = _run("-c", _NOTICE_SCRIPT, "cli", env=env)
    assert cold.returncode == 0, cold.stderr[-2000:]
    assert cold.stderr.count("jtongue: compiling") == 1 and notice in cold.stderr
    warm = _run("-c", _NOTICE_SCRIPT, "cli", env=env)
    assert warm.returncode == 0 and "compiling" not in warm.stderr, warm.stderr[-2000:]
    # the library itself prints nothing, on a cold cache too
    library = _run("-c", _NOTICE_SCRIPT, "library",
                   env={**env, "JTONGUE_CACHE_DIR": str(tmp_path / "other")})
    assert library.returncode == 0 and "compiling" not in library.stderr, library.stderr


def test_quick_compile_is_scoped_to_its_block():
    from fitting import _cache

    assert "one" not in _cache._quick
    with _cache.quick_compile():
        assert _cache._quick == {"one"}
        with _cache.quick_compile(("queue",)):
            assert _cache._quick == {"one", "queue"}
        assert _cache._quick == {"one"}
    assert not _cache._quick
    # the quick options are XLA CPU debug options and leave the default ones alone
    assert set(_cache.QUICK_COMPILE_OPTIONS) == {"xla_cpu_use_fusion_emitters",
                                                 "xla_backend_optimization_level"}
    assert not set(_cache.QUICK_COMPILE_OPTIONS) & set(_cache.COMPILER_OPTIONS)


def test_a_shipped_export_is_used_instead_of_tracing(tmp_path):
    import numpy as np

    from jtongue import _export

    def untraceable(x):
        raise AssertionError("traced")

    first = tmp_path / "cache" / "p.jaxexport"
    first.parent.mkdir()
    _export.compile_exported(lambda x: (3.0 * x,), [np.ones(2)], first)
    shipped = tmp_path / "shipped"
    shipped.mkdir()
    (shipped / first.name).write_bytes(first.read_bytes())
    fresh = tmp_path / "fresh" / first.name  # a new machine's cache: the shipped file serves
    fresh.parent.mkdir()
    exe = _export.compile_exported(untraceable, [np.ones(2)], fresh, shipped=shipped)
    assert float(exe(np.ones(2))[0][0]) == 3.0
    with pytest.raises(AssertionError, match="traced"):  # another name: traced, not shipped
        _export.compile_exported(untraceable, [np.ones(2)], fresh.with_name("q.jaxexport"),
                                 shipped=shipped)


def test_the_shipped_fit_program_is_the_one_jtongue_fit_uses():
    """A change to the traced sources (model, outline, problem, solver, settings) or to the
    jax/optimistix versions renames the program: then ``python -m fitting._ship`` must be
    run again, or a fresh install traces the solver on its first fit."""
    from fitting import _cache, fit_contour
    from fitting._ship import DEFAULT_CONTOURS
    from fitting.io import read_contour

    _cache._used.clear()
    for points in read_contour(DEFAULT_CONTOURS[0]).values():
        fit_contour(points)
    used = {p.name for p in _cache._used}
    shipped = {p.name for p in _cache.SHIPPED.glob("*.jaxexport")}
    assert used and used <= shipped, (
        f"fitting/programs/ is stale (uses {sorted(used)}, ships {sorted(shipped)}): run "
        f"python -m fitting._ship")
