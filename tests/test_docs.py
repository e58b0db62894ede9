"""The documentation holds: references, command lines, links and generated pages.

Every reference to a note in a docstring or message (`docs/methods.md §4`,
`docs/architecture.md`) must name a file under docs/, and every section it cites must be
a heading of that page. In README.md and docs/*.md, every `cttm ...` line of a shell
code block names an existing command and only options it accepts (and its --help
works), every relative link points to an existing file and heading, docs/results.md is
what `cttm.results_doc` renders from docs/results/*.json, and the README's headline
table is the one rendered from the demo's results.
"""

import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
FILES = sorted(p for d in ("src", "tests", "benchmarks") for p in (ROOT / d).rglob("*.py"))
NOTE = re.compile(r"(?<![\w/.])((?:methods|architecture|style|paper_map|SOURCE)\.md)\b")
SECTION = re.compile(r"docs/methods\.md,? §(\d+)")
OUTSIDE = re.compile(r"SOURCE\.md|testvectors|shared/")


def _text(path: Path) -> str:
    return path.read_text(encoding="utf-8")


def methods_sections() -> set[str]:
    return set(re.findall(r"^## (\d+)\. ", _text(DOCS / "methods.md"), flags=re.MULTILINE))


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_note_references_name_pages_under_docs(path):
    if path == Path(__file__):
        return
    text = _text(path)
    bare = NOTE.findall(text)
    assert not bare, f"{path.relative_to(ROOT)} names {bare} without docs/: point to docs/..."
    outside = OUTSIDE.findall(text)
    assert not outside, f"{path.relative_to(ROOT)} points outside the repository: {outside}"
    for name in re.findall(r"docs/([\w/]+\.md)", text):
        assert (DOCS / name).is_file(), f"{path.relative_to(ROOT)} cites missing docs/{name}"
    missing = set(SECTION.findall(text)) - methods_sections()
    assert not missing, f"{path.relative_to(ROOT)} cites docs/methods.md §{sorted(missing)}"


def test_the_checker_catches_an_outside_note():
    assert NOTE.findall("see methods.md §4") == ["methods.md"]
    assert NOTE.findall("see docs/methods.md §4") == []
    assert OUTSIDE.findall("(SOURCE.md in shared/data)")
    assert methods_sections() >= {str(i) for i in range(1, 10)}


# --- README.md and docs/*.md -------------------------------------------------------------

PAGES = [ROOT / "README.md", *sorted(DOCS.glob("*.md"))]
SHELL_BLOCKS = {"", "bash", "sh", "shell", "console"}
FENCE = re.compile(r"^```([\w+-]*)[^\n]*\n(.*?)^```", re.MULTILINE | re.DOTALL)
OPTION = re.compile(r"(?<![\w-])(--?[A-Za-z][\w-]*)")
LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\]]*\])*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")


def _page_id(path: Path) -> str:
    return str(path.relative_to(ROOT))


def shell_commands(text: str) -> list[str]:
    """The `cttm ...` command lines of a page's shell code blocks: continuation lines
    (a trailing backslash, or an open [ of an option synopsis) joined, comments cut."""
    commands = []
    for info, body in FENCE.findall(text):
        if info not in SHELL_BLOCKS:
            continue
        lines = body.splitlines()
        i = 0
        while i < len(lines):
            line = lines[i].strip()
            i += 1
            if line.startswith("$ "):
                line = line[2:]
            if not line.startswith("cttm "):
                continue
            while i < len(lines) and (line.endswith("\\") or line.count("[") > line.count("]")):
                line = line.rstrip("\\").rstrip() + " " + lines[i].strip()
                i += 1
            commands.append(re.sub(r"\s+#.*$", "", line).strip())
    return commands


def _cli():
    import typer

    import cttm.cli

    return typer.main.get_command(cttm.cli.app)


def _resolve(root, words: list[str]):
    """(command path, click command) named by the words after `cttm`, or (path, None)."""
    path, command = [], root
    for word in words:
        if word.startswith("-"):
            continue
        if hasattr(command, "commands"):  # a group (typer's own click, or click's)
            sub = command.commands.get(word)
            if sub is None:
                return path + [word], None
            path, command = path + [word], sub
        else:
            break
    return path, command


def _accepted(command) -> set[str]:
    return {opt for p in command.params for opt in (*p.opts, *p.secondary_opts)
            if opt.startswith("-")} | {"--help"}


def command_problems(line: str, root) -> list[str]:
    """What is wrong with one documented command line: an unknown command, a group named
    without a subcommand, or an option neither the command nor `cttm` itself accepts."""
    words = line.split()[1:]
    path, command = _resolve(root, words)
    if command is None:
        return [f"unknown command 'cttm {' '.join(path)}'"]
    if command is root or hasattr(command, "commands"):
        return [f"'cttm {' '.join(path)}' names no command"]
    accepted = _accepted(command) | _accepted(root)
    return [f"'cttm {' '.join(path)}' has no option {opt}" for opt in OPTION.findall(line)
            if opt not in accepted]


def documented_commands() -> list[tuple[str, str]]:
    return [(_page_id(page), line) for page in PAGES
            for line in shell_commands(page.read_text(encoding="utf-8"))]


def test_the_pages_document_commands():
    pages = {page for page, _ in documented_commands()}
    assert {"README.md", "docs/live.md", "docs/deploy.md"} <= pages


def test_every_documented_command_line_names_a_command_and_its_options():
    root = _cli()
    problems = [f"{page}: {line}\n    {p}" for page, line in documented_commands()
                for p in command_problems(line, root)]
    assert not problems, "\n".join(problems)


def test_every_documented_command_has_a_working_help():
    from typer.testing import CliRunner

    import cttm.cli

    root = _cli()
    paths = sorted({tuple(_resolve(root, line.split()[1:])[0])
                    for _, line in documented_commands()})
    runner = CliRunner()
    failed = []
    for path in paths:
        result = runner.invoke(cttm.cli.app, [*path, "--help"])
        if result.exit_code != 0:
            failed.append(f"cttm {' '.join(path)} --help: exit {result.exit_code}\n"
                          f"{result.output[-500:]}")
    assert not failed, "\n".join(failed)


def test_the_command_checker_catches_unknown_commands_and_options():
    root = _cli()
    text = ("```bash\ncttm evaluate synthetic --methods cttm \\\n    --no-such-flag 3  # x\n"
            "cttm no-such-command --out x\ncttm study\n```\n```text\ncttm · output\n```\n")
    lines = shell_commands(text)
    assert lines == ["cttm evaluate synthetic --methods cttm --no-such-flag 3",
                     "cttm no-such-command --out x", "cttm study"]
    assert command_problems(lines[0], root) == ["'cttm evaluate' has no option --no-such-flag"]
    assert command_problems(lines[1], root) == ["unknown command 'cttm no-such-command'"]
    assert command_problems(lines[2], root) == ["'cttm study' names no command"]
    assert command_problems("cttm study score S --out D [--unsure keep]", root) == []


def github_slug(heading: str) -> str:
    """GitHub's anchor for a heading: lower case, punctuation dropped, spaces → '-'."""
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading.strip().lower())
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def anchors(path: Path) -> set[str]:
    text = FENCE.sub("", path.read_text(encoding="utf-8"))
    seen: dict[str, int] = {}
    out = set()
    for heading in re.findall(r"^#{1,6}\s+(.+?)\s*#*\s*$", text, flags=re.MULTILINE):
        slug = github_slug(heading)
        n = seen.get(slug, 0)
        seen[slug] = n + 1
        out.add(slug if n == 0 else f"{slug}-{n}")
    return out


def relative_links(text: str) -> list[str]:
    text = FENCE.sub("", text)
    text = re.sub(r"`[^`\n]*`", "", text)
    return [target for target in LINK.findall(text)
            if not re.match(r"^[a-z][a-z0-9+.-]*:", target, flags=re.IGNORECASE)]


def link_problems(page: Path) -> list[str]:
    problems = []
    for target in relative_links(page.read_text(encoding="utf-8")):
        name, _, anchor = target.partition("#")
        file = page if not name else (page.parent / name).resolve()
        if not file.exists():
            problems.append(f"{target}: no such file")
        elif anchor and file.suffix == ".md" and anchor not in anchors(file):
            problems.append(f"{target}: no heading '#{anchor}' in {file.name}")
    return problems


@pytest.mark.parametrize("page", PAGES, ids=_page_id)
def test_relative_links_point_to_existing_files_and_headings(page):
    problems = link_problems(page)
    assert not problems, f"{_page_id(page)}: " + "; ".join(problems)


def test_the_link_checker_catches_missing_files_and_headings(tmp_path):
    (tmp_path / "b.md").write_text("# Your own loop, without LSL\n## τ and `x`\n## τ and x\n",
                                   encoding="utf-8")
    page = tmp_path / "a.md"
    page.write_text("[ok](b.md#your-own-loop-without-lsl) [ok](b.md#τ-and-x-1) "
                    "![img](missing.png) [bad](b.md#nowhere) [web](https://example.org) "
                    "`[not a link](nowhere.md)`\n", encoding="utf-8")
    assert link_problems(page) == ["missing.png: no such file",
                                   "b.md#nowhere: no heading '#nowhere' in b.md"]


RESULTS = DOCS / "results"


def test_results_page_is_rendered_from_the_results_files():
    from cttm.results_doc import render_results_doc

    files = sorted(RESULTS.glob("*.json"))
    assert files, "docs/results/ holds no results.json files"
    expected = render_results_doc(files)
    assert _text(DOCS / "results.md") == expected, (
        "docs/results.md is not what cttm.results_doc renders from docs/results/*.json: "
        "regenerate it (cttm tables docs/results/*.json --out docs/results.md)")


def test_the_readme_shows_the_demo_headline_table():
    from cttm.evaluation.results import read_results
    from cttm.results_doc import render_headline

    table = render_headline(read_results(RESULTS / "demo.json"))
    assert table in _text(ROOT / "README.md"), (
        "README.md lacks the headline table rendered from docs/results/demo.json:\n" + table)


def test_the_readme_shows_the_live_table_of_the_online_results():
    from cttm.results_doc import render_online_table

    path = RESULTS / "online" / "synthetic.json"
    table = render_online_table(json.loads(path.read_text(encoding="utf-8")))
    assert table in _text(ROOT / "README.md"), (
        f"README.md lacks the live table rendered from {path.relative_to(ROOT)}:\n" + table)


def test_the_readme_shows_the_overview_across_datasets():
    from cttm.evaluation.results import read_results
    from cttm.results_doc import render_overview

    table = render_overview([read_results(f) for f in sorted(RESULTS.glob("*.json"))])
    assert table in _text(ROOT / "README.md"), (
        "README.md lacks the overview rendered from docs/results/*.json:\n" + table)


def test_the_index_lists_every_page():
    listed = {Path(target.partition("#")[0]).name
              for target in relative_links(_text(DOCS / "index.md"))}
    pages = {page.name for page in DOCS.glob("*.md")} - {"index.md"}
    assert not pages - listed, f"docs/index.md does not list {sorted(pages - listed)}"
