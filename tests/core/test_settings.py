"""Settings stated once: for every setting, the dataclass default, the command line's default and
help, and report.json's parameters agree (the add-on's properties: tests/blender/test_addon_settings.py)."""

from __future__ import annotations

import argparse
import dataclasses

import pytest

from qnav_core.base.errors import OptionsError
from qnav_core.base.settings import build, default_of, parameters, replace_setting, walk
from qnav_core.cli.arguments import settings_from_args
from qnav_core.cli.commands import build_parser
from qnav_core.mission.run import MissionOptions
from qnav_core.planning import PlannerOptions

SETTINGS = [(path, f, spec) for path, f, spec in walk(MissionOptions)]


def subparser(name: str) -> argparse.ArgumentParser:
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return action.choices[name]


def option(parser: argparse.ArgumentParser, flag: str) -> argparse.Action:
    return next(a for a in parser._actions if flag in a.option_strings)


def test_settings_are_named_once():
    names = [spec.name for _, _, spec in SETTINGS]
    assert len(names) == len(set(names))
    # A flag's name is its setting's name (report.json's key, the add-on's property).
    for _, _, spec in SETTINGS:
        assert spec.flag == "--" + spec.name.replace("_", "-")


@pytest.mark.parametrize("command", ["fly", "bench"])
@pytest.mark.parametrize(("path", "field", "spec"), SETTINGS, ids=[s.name for _, _, s in SETTINGS])
def test_cli_default_and_help_come_from_the_dataclass(command, path, field, spec):
    parser = subparser(command)
    action = option(parser, spec.flag)
    default = default_of(field)
    # The flag itself defaults to None (unset); parsing nothing gives the dataclass default.
    assert action.default is None
    parsed = settings_from_args(MissionOptions, parser.parse_args(["--out", "x"]))
    node = parsed
    for name in path:
        node = getattr(node, name)
    assert node == default
    # The help states that default, written out here independently of the code.
    shown = {None: spec.none_means() or "none"}.get(default)
    if shown is None:
        if isinstance(default, tuple):
            shown = " ".join(f"{v:g}" for v in default)
        elif isinstance(default, float):
            shown = f"{default:g}" + (f" {spec.unit}" if spec.unit else "")
        else:
            shown = str(default)
    assert f"(default: {shown}" in action.help
    assert action.help.startswith(spec.help)


def test_the_time_budget_bug_is_gone():
    # qnav fly --help said 2 s while fly planned for 1 s: now one default, seen by all.
    help_text = option(subparser("fly"), "--time-budget").help
    assert "(default: 1 s" in help_text and PlannerOptions().time_budget == 1.0
    assert MissionOptions().planner.time_budget == 1.0
    args = subparser("plan").parse_args(["--out", "x"])
    assert settings_from_args(PlannerOptions, args).time_budget == 1.0
    # --iterations alone means iterations only.
    args = subparser("fly").parse_args(["--iterations", "50", "--out", "x"])
    options = settings_from_args(MissionOptions, args)
    assert options.planner.time_budget is None and options.planner.max_iterations == 50


def test_report_parameters_name_every_setting():
    options = MissionOptions.of(seed=4, v_max=1.5, wind=(1.0, 0.0, 0.0), margin="auto")
    p = parameters(options)
    assert set(p) == {spec.name for _, _, spec in SETTINGS}
    assert p["seed"] == 4 and p["v_max"] == 1.5 and p["wind"] == [1.0, 0.0, 0.0]
    assert p["margin"] == "auto"
    assert build(MissionOptions, p) == options  # read back exactly
    assert replace_setting(options, seed=7).planner.seed == 7


def test_ranges_are_checked_with_the_option_named():
    with pytest.raises(OptionsError, match="--v-max"):
        MissionOptions.of(v_max=0.0)
    with pytest.raises(OptionsError, match="--gusts"):
        MissionOptions.of(gusts=-1.0)
    with pytest.raises(OptionsError, match="unknown setting"):
        MissionOptions.of(speed=3.0)
    with pytest.raises(OptionsError, match="--planner"):
        MissionOptions.of(planner="prm")


def test_every_settings_group_is_a_frozen_dataclass():
    groups = {MissionOptions} | {type(getattr(MissionOptions(), f.name))
                                 for f in dataclasses.fields(MissionOptions) if "group" in f.metadata}
    for group in groups:
        assert dataclasses.is_dataclass(group) and group.__dataclass_params__.frozen


def test_a_boolean_setting_is_a_bare_flag_off_by_default():
    from qnav_core.base.settings import setting
    from qnav_core.cli.arguments import add_settings

    @dataclasses.dataclass(frozen=True)
    class Switched:
        loud: bool = setting(False, "--loud", "say more")

    parser = argparse.ArgumentParser(exit_on_error=False)
    add_settings(parser, Switched)
    action = option(parser, "--loud")
    assert action.help == "say more (default: off)" and action.nargs == 0
    assert settings_from_args(Switched, parser.parse_args([])) == Switched(loud=False)
    assert settings_from_args(Switched, parser.parse_args(["--loud"])) == Switched(loud=True)
    # A switch takes no value: "yes" is left over (refused by exiting on Python 3.11, by
    # ArgumentError where exit_on_error=False also covers leftovers, as on 3.13).
    with pytest.raises((SystemExit, argparse.ArgumentError)):
        parser.parse_args(["--loud", "yes"])
    assert parameters(Switched(loud=True)) == {"loud": True}
    spec = dataclasses.fields(Switched)[0].metadata["setting"]
    with pytest.raises(OptionsError, match="--loud: 'yes' is not on or off"):
        spec.check("yes")
    with pytest.raises(TypeError, match="off by default"):
        setting(True, "--quiet", "say less")
