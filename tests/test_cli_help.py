"""Every option and positional of `stylize` has help text; the main commands show examples;
options go before or after a subcommand's positionals (`keys add NAME --data-dir DIR`)."""

import argparse

import pytest

from service.cli import build_parser, main


def _parsers(parser: argparse.ArgumentParser, path: tuple[str, ...] = ("stylize",)):
    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _parsers(sub, (*path, name))


def _without_help(parser: argparse.ArgumentParser) -> list[str]:
    missing = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            # each subcommand's line in the parent's --help
            listed = {choice.dest for choice in action._choices_actions if choice.help}
            missing += [f"subcommand {name}" for name in action.choices if name not in listed]
        elif not action.help or action.help == argparse.SUPPRESS:
            missing.append("/".join(action.option_strings) or action.dest)
    return missing


def test_every_option_positional_and_subcommand_has_help():
    missing = {
        " ".join(path): gaps
        for path, parser in _parsers(build_parser())
        if (gaps := _without_help(parser))
    }
    assert missing == {}


@pytest.mark.parametrize("command", ["transfer", "style-code", "serve", "bvh", "train"])
def test_main_commands_show_examples(command, capsys):
    with pytest.raises(SystemExit) as done:
        main([command, "--help"])
    assert done.value.code == 0
    text = capsys.readouterr().out
    examples = text[text.index("examples:") :].splitlines()[1:]
    assert any(line.strip().startswith(f"stylize {command}") for line in examples), text


@pytest.mark.parametrize("where", ["before", "after"])
def test_keys_data_dir_before_or_after_the_action(where, tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("STYLIZE_DATABASE_URL", raising=False)
    data = str(tmp_path / "data")

    def keys(action: list[str]) -> int:
        if where == "before":
            return main(["keys", "--data-dir", data, *action])
        return main(["keys", *action, "--data-dir", data])

    assert keys(["add", "bob"]) == 0
    capsys.readouterr()
    assert keys(["list"]) == 0
    assert "bob" in capsys.readouterr().out


def test_keys_data_dir_after_the_action_wins():
    args = build_parser().parse_args(["keys", "--data-dir", "/a", "list", "--data-dir", "/b"])
    assert args.data_dir == "/b"
    assert build_parser().parse_args(["keys", "--data-dir", "/a", "list"]).data_dir == "/a"
