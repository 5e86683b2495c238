"""The ``hawt`` command: one table of verbs, one spelling of the scenario, flags that are honoured,
and one user-error base class that the command prints in one line with exit status 2."""

from __future__ import annotations

import argparse
import importlib
import inspect
import pkgutil
import subprocess
import sys
from pathlib import Path

import lab_paths  # noqa: F401  (bench/ on sys.path)
import pytest
from hawt_bringup.farm_config import FARM_LAYOUTS
from hawt_common.errors import HawtError
from hawt_fdi_common.registry import kind_names

from hawt_bringup import cli

SRC = Path(__file__).resolve().parents[1] / "src"
SCENARIO_VERBS = ("launch", "demo", "model", "simulate", "replay", "identify", "analyze", "scada")


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    parser = cli.build_parser()
    (sub,) = (a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def _options(p: argparse.ArgumentParser) -> dict[str, argparse.Action]:
    return {o: a for a in p._actions for o in a.option_strings}


def test_each_verb_is_one_module_in_the_table():
    for verb, module in cli.VERBS.items():
        sub = argparse.ArgumentParser().add_subparsers()
        importlib.import_module(module).register(sub)
        assert list(sub.choices) == [verb], f"{module}: expected to add only {verb!r}"
    assert list(_subparsers()) == list(cli.VERBS)


def test_the_scenario_is_given_as_scenario_file_by_every_verb(tmp_path):
    parsers = _subparsers()
    scenario = str(tmp_path / "s.yaml")
    for verb in SCENARIO_VERBS:
        assert "--scenario" in _options(parsers[verb]), verb
    for argv in (["launch"], ["demo"], ["model"], ["simulate", "--out", "o.npz"]):
        args = parsers[argv[0]].parse_args([*argv[1:], "--scenario", scenario])
        assert args.scenario == scenario
        with pytest.raises(SystemExit):  # the old positional spelling is refused
            cli.build_parser().parse_args([*argv, scenario])


def test_play_waits_for_discovery_with_its_own_flag():
    parsers = _subparsers()
    assert "--delay" in _options(parsers["model"])
    play = _options(parsers["play"])
    assert "--delay" not in play and "--discovery-wait" in play
    assert parsers["play"].parse_args(["b", "--discovery-wait", "2"]).discovery_wait == 2.0


def test_the_choices_come_from_the_code_that_owns_them():
    parsers = _subparsers()
    assert tuple(_options(parsers["replay"])["--estimator"].choices) == tuple(kind_names())
    assert tuple(_options(parsers["launch"])["--layout"].choices) == tuple(FARM_LAYOUTS)
    import bench_suite

    (what,) = (a for a in parsers["bench"]._actions if a.dest == "what")
    assert list(what.choices) == [*bench_suite.BENCHES, "all"]
    assert {"window", "sls"} <= set(bench_suite.BENCHES)


def test_demo_records_where_record_says(monkeypatch, tmp_path):
    seen = []
    monkeypatch.setattr("hawt_bringup.verbs.demo.cmd_launch", lambda a: seen.append(a.record))
    assert cli.main(["demo", "--record", str(tmp_path / "here")]) == 0
    assert cli.main(["demo"]) == 0
    assert seen[0] == str(tmp_path / "here")
    assert Path(seen[1]).parent == cli.REPO / "bags"


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["--layout", "shared"], "--layout: expected a farm"),
        (["--bag-per-turbine"], "--bag-per-turbine: expected a farm"),
        (["--turbines", "2", "--namespace", "/wt07"], "--namespace: expected one turbine"),
    ],
)
def test_launch_refuses_a_flag_it_would_ignore(argv, expected, capsys):
    assert cli.main(["launch", *argv]) == 2
    assert capsys.readouterr().err.startswith(f"hawt launch: {expected}")


def test_bench_runs_the_repository_benchmarks(monkeypatch):
    import bench_report
    import bench_suite

    ran = []
    for name in bench_suite.BENCHES:
        monkeypatch.setitem(bench_suite.BENCHES, name, lambda name=name: ran.append(name) or 0)
    monkeypatch.setitem(bench_suite.BENCHES, "sls", lambda: ran.append("sls") or 1)  # a miss
    monkeypatch.setattr(bench_report, "write_report", lambda: "docs/benchmarks.md")
    assert cli.main(["bench", "window"]) == 0 and ran == ["window"]
    assert cli.main(["bench", "all"]) == 1 and ran[1:] == list(bench_suite.BENCHES)


def test_bench_without_the_repository_says_so(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr("hawt_bringup.verbs.bench.BENCH", tmp_path / "bench")
    monkeypatch.delitem(sys.modules, "bench_suite", raising=False)
    assert cli.main(["bench", "kf"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("hawt bench: expected the repository's benchmarks in ")
    assert "no such folder" in err


def test_a_verb_of_a_package_not_installed_says_so(monkeypatch, capsys):
    monkeypatch.setitem(cli.VERBS, "ghost", "hawt_ghost.cli")
    assert cli.main(["ghost", "--any", "thing"]) == 2
    assert capsys.readouterr().err == (
        "hawt ghost: expected the package hawt_ghost to be installed (`make install` in the "
        "repository installs it), found it missing\n"
    )


def test_a_user_error_prints_one_line_and_exits_2(monkeypatch, tmp_path, capsys):
    def fails(_args):
        raise HawtError("expected a thing,\n  found another")

    monkeypatch.setattr("hawt_bringup.verbs.recover.cmd_recover", fails)
    assert cli.main(["recover", str(tmp_path)]) == 2
    assert capsys.readouterr().err == "hawt recover: expected a thing,; found another\n"
    missing = str(tmp_path / "nothing")
    for argv in (
        ["replay", missing, "--estimator", "kf"],
        ["identify", missing],
        ["report", missing],
        ["model", "--set", "sample_time=-1"],
    ):
        assert cli.main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.startswith(f"hawt {argv[0]}: ") and err.count("\n") == 1, err


def test_a_user_error_has_no_traceback(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("faults: {gain: {kind: sudden}}\n")
    r = subprocess.run(
        [sys.executable, "-m", "hawt_bringup.cli", "model", "--scenario", str(bad)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.startswith("hawt model: ") and r.stderr.count("\n") == 1, r.stderr


def _product_modules() -> list[str]:
    names = []
    for pkg in sorted(p.name for p in SRC.iterdir() if (p / "package.xml").exists()):
        root = importlib.import_module(pkg)
        names.append(pkg)
        names += [m.name for m in pkgutil.walk_packages(root.__path__, f"{pkg}.")]
    return names


def test_every_error_class_derives_from_the_user_error_base():
    """Each exception class a package defines is a HawtError, or says that it is internal (its
    docstring starts with 'Internal:'); warnings are not errors."""
    found, bad = [], []
    for name in _product_modules():
        for obj in vars(importlib.import_module(name)).values():
            if not (inspect.isclass(obj) and issubclass(obj, BaseException)):
                continue
            if obj.__module__ != name or issubclass(obj, Warning):
                continue
            found.append(obj)
            if not issubclass(obj, HawtError) and not (obj.__doc__ or "").startswith("Internal:"):
                bad.append(f"{name}.{obj.__name__}")
    assert len(found) >= 20 and not bad, f"expected HawtError subclasses, found {bad}"
    assert issubclass(importlib.import_module("hawt_common.config").ConfigError, ValueError)


def test_a_command_line_imports_the_module_of_its_verb_only():
    code = (
        "import sys\n"
        "from hawt_bringup.cli import main\n"
        "assert main(['model', '--json']) == 0\n"
        "others = {'asyncua', 'hawt_analysis', 'hawt_scada.cli', 'hawt_thesis', 'bench_suite'}\n"
        "loaded = {*sys.modules, *(m.partition('.')[0] for m in sys.modules)}\n"
        "print(sorted(loaded & others), file=sys.stderr)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and r.stderr.strip() == "[]", r.stderr[-2000:]
    assert '"Ad"' in r.stdout
