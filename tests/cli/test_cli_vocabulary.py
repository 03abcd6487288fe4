"""One option vocabulary: every subcommand's parser, walked from the top, spells a concept once."""

from __future__ import annotations

import argparse
from collections import defaultdict

import pytest

from delta_arc.cli import get_argument_parser, options
from delta_arc.errors import ConfigError
from delta_arc.sim.scenario import PLANTS

#: (longer option, shorter option) pairs whose shared last word is a coincidence, with why.
DISTINCT = {
    ("--sliding-mode", "--mode"): "the sliding-mode controller's file vs the design's mode",
}


def commands(parser: argparse.ArgumentParser, path: tuple[str, ...] = ()):
    """Every (sub)command's parser under ``parser``, found from its subparsers (none listed)."""
    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from commands(sub, (*path, name))


def visible_options(parser: argparse.ArgumentParser):
    """(option string, action) of every option shown in --help (hidden aliases left out)."""
    for action in parser._actions:
        if action.help == argparse.SUPPRESS or isinstance(action, argparse._HelpAction):
            continue
        for option in action.option_strings:
            if option.startswith("--"):
                yield option, action


def vocabulary_problems(parser: argparse.ArgumentParser, shared=options.VOCABULARY) -> list[str]:
    """What spells a concept two ways, or gives one spelling two meanings, across commands."""
    uses = defaultdict(list)  # option -> [(command, action)]
    spellings_of_dest = defaultdict(set)
    for path, p in commands(parser):
        name = " ".join(path) or "delta-arc"
        for option, action in visible_options(p):
            uses[option].append((name, action))
            spellings_of_dest[action.dest].add(tuple(sorted(action.option_strings)))
    problems = []
    for option, where in uses.items():
        names = sorted({name for name, _ in where})
        if len(names) > 1 and not any(o in shared for _, a in where for o in a.option_strings):
            problems.append(f"{option} in {names} is not in the shared vocabulary")
        shapes = {(a.dest, a.type, a.nargs, tuple(a.choices or ())) for _, a in where}
        if len(shapes) > 1:
            problems.append(
                f"{option} means different things in {names}: {sorted(map(str, shapes))}"
            )
    for dest, spellings in spellings_of_dest.items():
        if len(spellings) > 1:
            problems.append(f"one setting ({dest}) has the spellings {sorted(spellings)}")
    one_action = {frozenset(a.option_strings) for where in uses.values() for _, a in where}
    for option in uses:
        for other in uses:
            if other == option or (option, other) in DISTINCT:
                continue
            if any({option, other} <= strings for strings in one_action):
                continue  # --video / --no-video: one toggle
            if option.endswith("-" + other.removeprefix("--")):
                problems.append(f"{option} and {other}: one concept spelled two ways?")
            if option == "--no-" + other.removeprefix("--"):
                negations = {a for _, a in uses[option]}
                if any(a not in negations for _, a in uses[other]):
                    problems.append(f"{option} and {other} are two options, not one toggle")
    return problems


def test_every_subcommand_spells_each_concept_once() -> None:
    assert vocabulary_problems(get_argument_parser()) == []


def test_the_walk_reaches_every_subcommand() -> None:
    found = {" ".join(path) for path, _ in commands(get_argument_parser())}
    assert {"simulate", "render", "view", "sweep", "reproduce", "study robustness"} <= found


def test_the_check_catches_a_concept_spelled_two_ways() -> None:
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers()
    a, b, c = (sub.add_parser(name) for name in ("a", "b", "c"))
    a.add_argument("--video-width", type=int, help="width")
    b.add_argument("--width", type=int, help="width")
    a.add_argument("--speed", type=float, dest="video_speed", help="video")
    c.add_argument("--speed", type=float, dest="viewer_speed", help="viewer")
    b.add_argument("--no-video", action="store_true", help="skip it")
    c.add_argument("--video", action="store_true", help="make it")
    problems = "\n".join(vocabulary_problems(parser, shared={"--speed": "?"}))
    assert "--video-width and --width" in problems
    assert "--speed means different things" in problems
    assert "--no-video and --video are two options" in problems


def test_every_shared_spelling_is_used_by_two_commands() -> None:
    counts = defaultdict(set)
    for path, p in commands(get_argument_parser()):
        for option, _ in visible_options(p):
            counts[option].add(path)
    assert {
        option: len(counts[option]) for option in options.VOCABULARY if len(counts[option]) < 2
    } == {}


def test_every_visible_option_says_what_it_does() -> None:
    missing = [
        f"{' '.join(path)} {option}"
        for path, p in commands(get_argument_parser())
        for option, action in visible_options(p)
        if not action.help
    ]
    assert missing == []


def test_the_plant_choices_are_the_scenarios() -> None:
    plants = [
        tuple(action.choices)
        for _, p in commands(get_argument_parser())
        for option, action in visible_options(p)
        if option == "--plant"
    ]
    assert plants and set(plants) == {PLANTS}
    from delta_arc.sim import runner

    assert tuple(runner.PLANTS) == PLANTS  # the runner builds exactly the plants a scenario names


DEPRECATED = [
    (["simulate", "--out", "o", "--fps", "24"], "video_fps", 24.0, "--video-fps"),
    (["simulate", "--out", "o", "--speed", "2"], "video_speed", 2.0, "--video-speed"),
    (["render", "r", "--fps", "24"], "video_fps", 24.0, "--video-fps"),
    (["render", "r", "--width", "320"], "video_width", 320, "--video-width"),
    (["render", "r", "--height", "240"], "video_height", 240, "--video-height"),
    (["render", "r", "--speed", "2"], "video_speed", 2.0, "--video-speed"),
    (["view", "r", "--speed", "0.5"], "viewer_speed", 0.5, "--viewer-speed"),
    (["sweep", "--out", "o", "--base", "paper"], "scenario", "paper", "--scenario"),
]


@pytest.mark.parametrize(("argv", "dest", "value", "new"), DEPRECATED)
def test_an_old_spelling_still_works_for_one_release_with_a_note(
    argv, dest, value, new, capsys
) -> None:
    old = argv[-2]
    args = get_argument_parser().parse_args(argv)
    note = capsys.readouterr().err.strip().splitlines()
    assert getattr(args, dest) == value
    assert len(note) == 1 and old in note[0] and "deprecated" in note[0] and new in note[0]
    replaced = get_argument_parser().parse_args([*argv[:-2], new, argv[-1]])
    assert getattr(replaced, dest) == value
    assert capsys.readouterr().err == ""


def _resolve(executor=None, dask=None, workers=None):
    return options.executor_from_args(
        argparse.Namespace(executor=executor, dask=dask, workers=workers)
    )


@pytest.mark.parametrize(
    ("given", "resolved"),
    [
        ({}, ("process", None, None)),
        ({"dask": "tcp://h:8786"}, ("dask", "tcp://h:8786", None)),
        ({"executor": "dask"}, ("dask", "local", None)),
        ({"executor": "serial", "workers": 2}, ("serial", None, 2)),
    ],
)
def test_the_executor_options_resolve_one_way(given, resolved) -> None:
    assert _resolve(**given) == resolved


@pytest.mark.parametrize(
    ("given", "flag"),
    [({"executor": "serial", "dask": "local"}, "--dask"), ({"workers": 0}, "--workers")],
)
def test_contradicting_executor_options_are_refused(given, flag) -> None:
    with pytest.raises(ConfigError, match=flag):
        _resolve(**given)


@pytest.mark.parametrize("command", ["sweep", "reproduce", "study robustness"])
def test_every_command_that_runs_many_resolves_the_executor_the_same_way(command) -> None:
    argv = [*command.split(), "--out", "o", "--dask", "local"]
    args = get_argument_parser().parse_args(argv)
    assert options.executor_from_args(args)[:2] == ("dask", "local")
