"""Every command's help: exits 0, lists every option, reads cleanly at the terminal width, and every
default it states is the parser's (or, where the parser leaves it to the command, the real one)."""

from __future__ import annotations

import argparse
import re

import pytest

from supsafe.cli.main import build_parser, main
from supsafe.cli.options import DEPRECATED_ALIASES

WIDTH = 80  # COLUMNS in these tests; argparse wraps at COLUMNS - 2


def _commands(parser: argparse.ArgumentParser, path=()):
    """(argv prefix, parser) for the top-level parser and every sub-command, depth first."""
    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _commands(sub, path + (name,))


COMMANDS = list(_commands(build_parser()))
IDS = [" ".join(p) or "supsafe" for p, _ in COMMANDS]


def _help(capsys, monkeypatch, path) -> str:
    monkeypatch.setenv("COLUMNS", str(WIDTH))
    assert main([*path, "--help"]) == 0
    return capsys.readouterr().out


def test_every_group_is_walked():
    names = {" ".join(p) for p, _ in COMMANDS}
    for cmd in ("kernel build", "kernel audit", "kernel export", "kernel show", "map generate", "map info",
                "sim replay", "train", "evaluate", "demo", "reproduce sim", "reproduce real", "ros2 train",
                "bench supervisor", "bench env"):
        assert cmd in names


@pytest.mark.parametrize("path, parser", COMMANDS, ids=IDS)
def test_help_lists_every_option_and_reads_cleanly(capsys, monkeypatch, path, parser):
    text = _help(capsys, monkeypatch, path)
    for action in parser._actions:
        if action.help == argparse.SUPPRESS:
            continue
        for option in action.option_strings:
            if option in DEPRECATED_ALIASES:
                assert re.search(rf"{re.escape(option)}\b", text) is None, f"{option} is a hidden alias"
            else:
                assert option in text, f"{option} missing from `{' '.join(path)} --help`"
    for line in text.splitlines():
        assert len(line) <= WIDTH, f"too long: {line!r}"
        body = line.strip()
        assert "  " not in body or re.match(r"^-\S.*?\S  +\S", body) or re.match(r"^\S+  +\S", body), \
            f"doubled space inside a text: {line!r}"
        assert not body.endswith(("(", "[", " -")), f"dangling text: {line!r}"
    # parentheses and brackets close within each option's help (and within the description)
    for action in parser._actions:
        if action.help and action.help != argparse.SUPPRESS:
            helptext = action.help % {"default": action.default, "prog": parser.prog}
            assert helptext.count("(") == helptext.count(")"), helptext
            assert helptext.count("[") == helptext.count("]"), helptext
            assert "((" not in helptext and ") (" not in helptext.replace(") (default", ""), helptext
    if parser.description:
        assert parser.description.count("(") == parser.description.count(")")
        assert "`" not in parser.description, "markdown in a help text"


_STATED_DEFAULT = re.compile(r"\(default: (.+?)\)(?:$|[ .;,])", re.S)


@pytest.mark.parametrize("path, parser", COMMANDS, ids=IDS)
def test_stated_defaults_are_the_parsers(path, parser):
    for action in parser._actions:
        if not action.help or action.help == argparse.SUPPRESS or not action.option_strings:
            continue
        helptext = " ".join((action.help % {"default": action.default}).split())
        stated = _STATED_DEFAULT.findall(helptext)
        if action.default in (None, False, argparse.SUPPRESS):
            continue  # the command fills it in; checked against the real value below where it is a number
        assert stated, f"{' '.join(path)} {action.option_strings[0]}: default {action.default!r} not stated"
        first = stated[-1].split(";")[0]
        assert first == str(action.default) or first.startswith(f"{action.default}, "), (path, action.option_strings)


def _stated(parser_path, option) -> str:
    parser = dict(COMMANDS)[tuple(parser_path.split())]
    action = next(a for a in parser._actions if option in a.option_strings)
    return " ".join(action.help.split())


def test_defaults_left_to_the_command_are_the_real_ones():
    from supsafe import _core
    from supsafe.rl.train_config import TrainConfig
    from supsafe.ros2.node import DEFAULTS
    from supsafe.studies.real import RealStudyConfig
    from supsafe.studies.sim import StudyConfig

    full, quick = StudyConfig(), StudyConfig.quick_version()
    assert f"(default: {full.seeds}; --quick {quick.seeds})" in _stated("reproduce sim", "--seeds")
    assert f"(default: {full.eval_laps}; --quick {quick.eval_laps})" in _stated("reproduce sim", "--laps")
    assert f"(default: {full.baseline_steps}; --quick {quick.baseline_steps})" in _stated("reproduce sim",
                                                                                         "--baseline-steps")
    assert f"(default: {full.select_rounds})" in _stated("reproduce sim", "--select-rounds")
    # the paper's constant noise is the default (the help once said "default 0")
    assert full.exploration_noise_final is None and "(default: paper)" in _stated("reproduce sim", "--noise-final")
    assert "a constant 0.1" in _stated("reproduce sim", "--noise-final")
    real, real_quick = RealStudyConfig(), RealStudyConfig.quick_version()
    assert f"(default: {real.test_laps}; --quick {real_quick.test_laps})" in _stated("reproduce real", "--test-laps")
    assert f"(default: {real.updates_per_tick})" in _stated("reproduce real", "--updates-per-tick")
    assert f"(default: {TrainConfig.steps})" in _stated("train", "--steps")
    robust, paper = _core.KernelParams.robust(), _core.KernelParams.paper()
    assert f"(default: robust {robust.headings}, paper {paper.headings})" in _stated("kernel build", "--headings")
    assert f"(default: {robust.cells_per_metre:g})" in _stated("kernel build", "--cells-per-metre")
    assert f"(default: robust {robust.margin:g}, paper {paper.margin:g})" in _stated("kernel build", "--margin")
    assert f"(default: {DEFAULTS['updates_per_tick']})" in _stated("ros2 train", "--updates-per-tick")
    assert f"(default: {DEFAULTS['out_dir']})" in _stated("ros2 train", "--out")


def test_demo_help_is_not_garbled(capsys, monkeypatch):
    text = _help(capsys, monkeypatch, ["demo"])
    assert "`supsafe demo`" not in text and "crashes,\n   (one" not in text
    assert "(1) build the map's viability kernel" in " ".join(text.split())


def test_shared_options_are_spelled_and_worded_alike():
    """--map, --kernel-profile, --kernel, --seed, --json and --force: one spelling and one help
    text wherever they appear (the defaults aside)."""
    seen: dict[str, set] = {}
    for _, parser in COMMANDS:
        for action in parser._actions:
            for option in ("--map", "--kernel-profile", "--kernel", "--seed", "--json", "--force", "--out"):
                if option in action.option_strings and action.help:
                    seen.setdefault(option, set()).add(re.sub(r" \(default: .*\)$", "", " ".join(action.help.split())))
    assert seen["--kernel-profile"] == {"viability-kernel profile, robust: sound, paper: the authors' choices"}
    assert len(seen["--json"]) == 1 and len(seen["--force"]) == 1 and len(seen["--kernel"]) == 1
    assert len({h.split(":")[0] for h in seen["--seed"]}) == 1
    assert all(h.startswith("shipped map name or map_server yaml") for h in seen["--map"])
    for _, parser in COMMANDS:  # the kernel profile is a choice everywhere
        for action in parser._actions:
            if "--kernel-profile" in action.option_strings:
                assert tuple(action.choices) == ("robust", "paper")
            assert "--output" not in action.option_strings or "--out" in action.option_strings
