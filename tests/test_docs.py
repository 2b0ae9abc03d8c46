"""Every code block of README.md and docs/*.md still runs or parses, and every link resolves.

The convention (docs/tests.md says the same for writers): the first word of a fenced block's
info string is its language, and a second word ``no-run`` asks for a check instead of a run.

- ``python`` and ``sh``: run. The runnable blocks of one file run in document order in one
  temporary folder, which holds ``scene.xml`` (a copy of ``tests/data/small.xml``, 48 x 32
  pixels) and a copy of ``configs/``: the Python ones in one fresh interpreter and one
  namespace (a traceback names the Markdown file and its line), the shell ones with ``bash -e
  -o pipefail``, with this interpreter's ``bin`` (``progressive``) first on the ``PATH``.
- ``python no-run``: compiled, and its import statements run.
- ``sh no-run``: ``bash -n``; every ``progressive ...`` command in it must parse with the
  command's own argument parser, and every ``python -m MODULE`` must name an importable module.
- ``text``: when it is a ``progressive ...`` synopsis, every ``--flag`` in it must be a flag of
  that subcommand; other text is not checked.
- ``xml``, ``toml``, ``json``: parsed.

A block with no info string, or with a language not listed, fails. Mark ``no-run`` what needs
files the folder lacks, a cluster, or more than a few seconds (say why in the block).
"""

from __future__ import annotations

import ast
import importlib.util
import json
import os
import re
import shlex
import shutil
import subprocess
import sys
import tomllib
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
LANGUAGES = {"python", "sh", "text", "xml", "toml", "json"}
FENCE = re.compile(r"^(?P<indent> *)(?P<fence>```+)(?P<info>.*)$")


@dataclass(frozen=True)
class Block:
    path: Path
    line: int  # 1-based line of the opening fence
    lang: str
    run: bool
    source: str

    @property
    def id(self) -> str:
        return f"{self.path.relative_to(ROOT)}:{self.line}"


def read_blocks(path: Path) -> list[Block]:
    blocks, lines, i = [], path.read_text(encoding="utf-8").splitlines(), 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        indent, fence, words = len(m["indent"]), m["fence"], m["info"].split()
        body, j = [], i + 1
        while j < len(lines) and not lines[j].strip().startswith(fence):
            body.append(lines[j][indent:])
            j += 1
        lang = words[0] if words else ""
        blocks.append(Block(path, i + 1, lang, "no-run" not in words[1:], "\n".join(body) + "\n"))
        i = j + 1
    return blocks


BLOCKS = [b for p in DOCS for b in read_blocks(p)]


def blocks_of(lang: str, *, run: bool) -> list:
    return [pytest.param(b, id=b.id) for b in BLOCKS if b.lang == lang and b.run is run]


def test_the_docs_have_blocks():
    assert len(DOCS) > 10 and sum(b.lang == "python" and b.run for b in BLOCKS) > 10


@pytest.mark.parametrize("block", [pytest.param(b, id=b.id) for b in BLOCKS])
def test_every_block_names_a_known_language(block):
    assert block.lang in LANGUAGES, (
        f"{block.id}: give the block an info string, one of {sorted(LANGUAGES)} "
        "(optionally followed by no-run); see tests/test_docs.py"
    )


# ---- running ---------------------------------------------------------------------------------


@pytest.fixture
def workdir(tmp_path):
    shutil.copy(ROOT / "tests" / "data" / "small.xml", tmp_path / "scene.xml")
    shutil.copytree(ROOT / "configs", tmp_path / "configs")
    return tmp_path


def _env() -> dict:
    env = dict(os.environ, MPLBACKEND="Agg")
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    return env


# Runs the blocks of one file in document order: the Python ones in one namespace, compiled
# with the Markdown file as the file name and padded to the fence's line (a traceback then points
# into the Markdown); the shell ones with bash, in the same folder.
_DRIVER = """
import json, subprocess, sys
ns = {"__name__": "__main__"}
for b in json.load(open(sys.argv[1])):
    if b["lang"] == "python":
        exec(compile("\\n" * b["line"] + b["source"], b["path"], "exec"), ns)
        continue
    proc = subprocess.run(["bash", "-e", "-o", "pipefail", "-c", b["source"]],
                          capture_output=True, text=True)
    if proc.returncode:
        sys.exit(f"{b['path']}:{b['line']}: the sh block exited {proc.returncode}:\\n"
                 f"{proc.stdout[-2000:]}\\n{proc.stderr[-4000:]}")
"""

RUNNABLE = ("python", "sh")
RUN_FILES = sorted({b.path for b in BLOCKS if b.lang in RUNNABLE and b.run})


@pytest.mark.slow
@pytest.mark.parametrize("path", RUN_FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_blocks_run(path, workdir):
    blocks = [
        {"path": str(b.path), "line": b.line, "lang": b.lang, "source": b.source}
        for b in BLOCKS
        if b.path == path and b.lang in RUNNABLE and b.run
    ]
    (workdir / "blocks.json").write_text(json.dumps(blocks))
    proc = subprocess.run(
        [sys.executable, "-c", _DRIVER, "blocks.json"],
        cwd=workdir,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, f"{path.relative_to(ROOT)}:\n{proc.stderr[-6000:]}"


# ---- parsing ---------------------------------------------------------------------------------


@pytest.mark.parametrize("block", blocks_of("python", run=False))
def test_python_no_run_blocks_compile_and_import(block):
    tree = ast.parse(block.source, filename=block.id)
    imports = ast.Module([n for n in tree.body if isinstance(n, (ast.Import, ast.ImportFrom))], [])
    exec(compile(imports, block.id, "exec"), {})


def _commands(source: str):
    """The simple commands of a shell block, as argument lists (no expansion)."""
    text = re.sub(r"\\\n", " ", source)
    for line in text.splitlines():
        lexer = shlex.shlex(line, posix=True, punctuation_chars=";&|")
        lexer.whitespace_split = True
        lexer.commenters = "#"
        words = []
        for token in lexer:
            if token and set(token) <= set(";&|"):
                if words:
                    yield words
                words = []
            else:
                words.append(token)
        if words:
            yield words


def _parser():
    from progressive.cli import build_parser

    return build_parser()


def _check_command(argv: list[str], where: str) -> None:
    name = Path(argv[0]).name
    if name == "progressive":
        try:
            _parser().parse_args(argv[1:])
        except SystemExit as exc:
            assert exc.code == 0, f"{where}: {shlex.join(argv)} does not parse (exit {exc.code})"
    if name.startswith("python") and "-m" in argv:
        module = argv[argv.index("-m") + 1]
        assert importlib.util.find_spec(module) is not None, f"{where}: no module {module}"


@pytest.mark.parametrize("block", blocks_of("sh", run=False))
def test_sh_no_run_blocks_parse(block):
    proc = subprocess.run(["bash", "-n", "-c", block.source], capture_output=True, text=True)
    assert proc.returncode == 0, f"{block.id}: {proc.stderr}"
    for argv in _commands(block.source):
        _check_command(argv, block.id)


def _subcommand_flags(name: str) -> set[str]:
    (sub,) = [a for a in _parser()._actions if a.dest == "command"]
    return set(sub.choices[name]._option_string_actions)


@pytest.mark.parametrize("block", blocks_of("text", run=True))
def test_synopsis_flags_exist(block):
    commands = re.split(r"^(?=progressive )", block.source, flags=re.M)
    for command in (c for c in commands if c.startswith("progressive ")):
        name = command.split()[1]
        unknown = set(re.findall(r"(?<![\w-])--[a-z][a-z-]*", command)) - _subcommand_flags(name)
        assert not unknown, f"{block.id}: progressive {name} has no {sorted(unknown)}"


@pytest.mark.parametrize(
    "block",
    [*blocks_of("xml", run=True), *blocks_of("toml", run=True), *blocks_of("json", run=True)],
)
def test_data_blocks_parse(block):
    {"xml": ET.fromstring, "toml": tomllib.loads, "json": json.loads}[block.lang](block.source)


# ---- prose -----------------------------------------------------------------------------------


def _without_blocks(path: Path) -> str:
    return re.sub(
        r"^ *```.*?^ *```[^\n]*$", "", path.read_text(encoding="utf-8"), flags=re.M | re.S
    )


def _slug(heading: str) -> str:
    """GitHub's anchor of a heading."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def _anchors(path: Path) -> set[str]:
    return {_slug(m[1]) for m in re.finditer(r"^#+ +(.+)$", _without_blocks(path), re.M)}


@pytest.mark.parametrize("path", DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_links_resolve(path):
    prose = re.sub(r"`[^`\n]*`", "", _without_blocks(path))  # links, not code that looks like one
    for target in re.findall(r"\]\(([^)\s]+)\)", prose):
        if re.match(r"[a-z]+:", target):
            continue  # a web address
        file, _, anchor = target.partition("#")
        resolved = (path.parent / file).resolve() if file else path
        assert resolved.exists(), f"{path.relative_to(ROOT)}: the link {target} points nowhere"
        if anchor and resolved.suffix == ".md":
            assert anchor in _anchors(resolved), (
                f"{path.relative_to(ROOT)}: {resolved.name} has no heading #{anchor}"
            )


def test_named_benchmark_modules_exist():
    for path in DOCS:
        for module in re.findall(r"python -m (benchmarks\.\w+)", path.read_text(encoding="utf-8")):
            assert importlib.util.find_spec(module) is not None, (
                f"{path.relative_to(ROOT)} names {module}, which does not exist"
            )
