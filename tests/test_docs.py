"""The user guide's examples run as the guide says they do (``docs/*.md``).

Every fenced block of every page is one test case, named ``PAGE:INDEX:LANGUAGE``. The first
word of the fence's info string is the block's language, the other words qualify it:

- ``python``: executed in a fresh namespace;
- ``console``: each ``$ flapnav ...`` line goes through :func:`flapnav.cli.main`
  (``shlex.split``, without the leading ``flapnav``) and must exit 0; in a
  ``console fails`` block every command must exit 2 (bad input). Other lines of a console
  block are shown output and are not checked;
- ``toml world`` / ``toml params`` / ``toml perception``: a world file
  (:func:`flapnav.world.load_world`), a parameter file (:func:`flapnav.params.load_params`)
  or a perception parameter file
  (:func:`flapnav.flight.perception_params.load_perception`) that must load;
- ``csv``: a recording that :func:`flapnav.recorded.read_csv` must accept;
- ``json``: text that must parse as JSON; ``text``: shown output or a synopsis, not checked.

A toml or csv block qualified ``invalid`` must instead be rejected with a ConfigError. A
block with ``file=PATH`` is a file of the page: before any later block of the same page runs,
it is written at ``PATH`` (relative to the working directory). Each test runs in its own
temporary working directory, so examples write relative paths such as ``out/...``.
"""

from __future__ import annotations

import argparse
import json
import linecache
import re
import shlex
from dataclasses import dataclass
from pathlib import Path

import pytest

from flapnav import api
from flapnav.cli import EXIT_BAD_INPUT, build_parser, main
from flapnav.config import ConfigError
from flapnav.flight.perception_params import load_perception
from flapnav.params import load_params
from flapnav.recorded import read_csv
from flapnav.world import load_world

DOCS = Path(__file__).resolve().parent.parent / "docs"
PAGES = ("concepts", "cli", "world-format", "extending", "recorded-data", "python-api")
LANGUAGES = ("python", "console", "toml", "csv", "json", "text")
QUALIFIERS = {
    "console": {"fails"},
    "toml": {"world", "params", "perception", "invalid"},
    "csv": {"invalid"},
}
FENCE = re.compile(r"^```([^\n`]*)\n(.*?)^```[ \t]*$", re.MULTILINE | re.DOTALL)
PROMPT = "$ "


@dataclass(frozen=True)
class Block:
    """One fenced block of a page."""

    page: str
    index: int
    line: int
    language: str
    words: frozenset[str]
    file: str | None
    text: str

    @property
    def name(self) -> str:
        return f"{self.page}:{self.index}:{self.language}"

    @property
    def where(self) -> str:
        return f"docs/{self.page} block {self.index} (line {self.line})"


def _parse_info(info: str) -> tuple[str, frozenset[str], str | None]:
    language, *rest = info.split() or [""]
    files = [word.removeprefix("file=") for word in rest if word.startswith("file=")]
    words = frozenset(word for word in rest if not word.startswith("file="))
    return language, words, files[0] if files else None


def page_blocks(path: Path) -> list[Block]:
    """The fenced blocks of one page, in order."""
    text = path.read_text(encoding="utf-8")
    blocks = []
    for index, match in enumerate(FENCE.finditer(text)):
        language, words, file = _parse_info(match.group(1))
        line = text.count("\n", 0, match.start()) + 1
        blocks.append(Block(path.name, index, line, language, words, file, match.group(2)))
    return blocks


def all_blocks() -> list[Block]:
    return [block for path in sorted(DOCS.glob("*.md")) for block in page_blocks(path)]


BLOCKS = all_blocks()


def _write_page_files(block: Block) -> None:
    """Write the file blocks of the page up to (and including) ``block``."""
    for earlier in page_blocks(DOCS / block.page)[: block.index + 1]:
        if earlier.file is not None:
            target = Path(earlier.file)
            assert not target.is_absolute() and ".." not in target.parts, earlier.where
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_text(earlier.text, encoding="utf-8")


def _commands(block: Block) -> list[list[str]]:
    commands = []
    for line in block.text.splitlines():
        if not line.startswith(PROMPT):
            continue
        argv = shlex.split(line.removeprefix(PROMPT))
        assert argv[:1] == ["flapnav"], f"{block.where}: not a flapnav command: {line!r}"
        commands.append(argv[1:])
    return commands


def _run_console(block: Block, capsys: pytest.CaptureFixture[str]) -> None:
    commands = _commands(block)
    assert commands, f"{block.where}: a console block without a '$ flapnav' line"
    expected = EXIT_BAD_INPUT if "fails" in block.words else 0
    for argv in commands:
        code = main(argv)
        out, err = capsys.readouterr()
        assert code == expected, (
            f"{block.where}: `flapnav {shlex.join(argv)}` exited {code}, not {expected}\n"
            f"stdout:\n{out}\nstderr:\n{err}"
        )


def _load_file(block: Block) -> None:
    path = Path(block.file or f"block-{block.index}.{block.language}")
    if block.file is None:
        path.write_text(block.text, encoding="utf-8")
    if block.language == "csv":
        read_csv(path)
    elif "world" in block.words:
        load_world(path)
    elif "params" in block.words:
        load_params(path)
    elif "perception" in block.words:
        load_perception(path)
    else:
        pytest.fail(f"{block.where}: a toml block must say `world`, `params` or `perception`")


def _check_file(block: Block) -> None:
    if "invalid" in block.words:
        with pytest.raises(ConfigError):
            _load_file(block)
    else:
        _load_file(block)


@pytest.mark.parametrize("block", BLOCKS, ids=[b.name for b in BLOCKS])
def test_block(
    block: Block,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert block.language in LANGUAGES, f"{block.where}: unknown language {block.language!r}"
    unknown = block.words - QUALIFIERS.get(block.language, set())
    assert not unknown, f"{block.where}: unknown qualifiers {sorted(unknown)}"
    if block.file is not None:
        assert block.language in ("toml", "csv"), f"{block.where}: only toml/csv make files"
    monkeypatch.chdir(tmp_path)
    _write_page_files(block)
    if block.language == "python":
        code = compile(block.text, block.where, "exec")
        lines = block.text.splitlines(keepends=True)
        linecache.cache[block.where] = (len(block.text), None, lines, block.where)
        exec(code, {"__name__": f"docs_{block.page[:-3].replace('-', '_')}_{block.index}"})
    elif block.language == "console":
        _run_console(block, capsys)
    elif block.language in ("toml", "csv"):
        _check_file(block)
    elif block.language == "json":
        json.loads(block.text)
    else:
        assert not _commands(block), f"{block.where}: commands belong in a console block"


def test_the_guide_has_its_pages_and_examples() -> None:
    index = (DOCS / "index.md").read_text(encoding="utf-8")
    for page in PAGES:
        assert (DOCS / f"{page}.md").is_file(), page
        assert f"({page}.md)" in index, f"index.md does not link {page}.md"
        kinds = {b.language for b in page_blocks(DOCS / f"{page}.md")}
        assert kinds & {"python", "console"}, f"{page}.md has no runnable example"


def test_relative_links_resolve() -> None:
    link = re.compile(r"\]\(([^)#\s]+)(#[^)\s]*)?\)")
    for path in sorted(DOCS.glob("*.md")):
        for target, _ in link.findall(path.read_text(encoding="utf-8")):
            if "://" in target:
                continue
            assert (path.parent / target).exists(), f"{path.name}: broken link {target}"


def _subcommands(
    parser: argparse.ArgumentParser, prefix: str = ""
) -> dict[str, argparse.ArgumentParser]:
    found = {}
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                full = f"{prefix} {name}".strip()
                found[full] = sub
                found.update(_subcommands(sub, full))
    return found


def test_cli_page_names_every_command_and_option() -> None:
    text = (DOCS / "cli.md").read_text(encoding="utf-8")
    for command, parser in _subcommands(build_parser()).items():
        assert f"flapnav {command}" in text, f"cli.md does not describe `flapnav {command}`"
        for action in parser._actions:
            for option in action.option_strings:
                if option.startswith("--") and option != "--help":
                    assert f"`{option}" in text, f"cli.md misses {option} of {command}"


def test_api_page_names_every_function() -> None:
    text = (DOCS / "python-api.md").read_text(encoding="utf-8")
    for name in api.__all__:
        assert f"flapnav.{name}" in text, f"python-api.md does not describe flapnav.{name}"
