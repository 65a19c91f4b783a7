"""Every snippet in the docs runs as written (issue 16).

For each page (README.md and docs/*.md; docs/cli.md is the generated --help text), the test
runs the page's snippets in document order in one fresh folder, so a later snippet may use a
file an earlier one made, exactly as a reader who types them one after another:

* fenced ``bash`` / ``sh`` blocks and indented command blocks (four spaces) with bash,
* fenced ``python`` blocks with this Python,
* on the user-guide pages (README.md, docs/index.md) also the inline commands
  (`` `grav-design ...` ``) of the text, in order (but not those in :data:`NEVER_ENDS`).

Not run: setup commands (``pip install``, ``python3 -m venv``, ``bash scripts/setup-...``;
the test runs inside the installed environment), blocks in other languages (YAML, JSON,
output listings), and a block right after an ``<!-- not run: REASON -->`` comment, which must
say why (a signature, a cluster address, a data folder the reader has to supply).
The folder holds ``examples/`` (a link to the repository's), as the guide is read from the
repository folder.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import DEMO_COMMAND

REPO = Path(__file__).resolve().parents[1]
PAGES = [REPO / "README.md", *sorted(p for p in (REPO / "docs").glob("*.md") if p.name != "cli.md")]
GUIDE_PAGES = {"README.md", "index.md"}
SETUP = re.compile(r"^\s*(pip3? install|python3? -m (venv|pip)|bash scripts/setup-|\. \.venv/bin/activate)")
SKIP = re.compile(r"<!--\s*not run:\s*(\S[^>]*?)\s*-->\s*$")
#: Inline commands that do not end by themselves or need a display, with the reason; the
#: tests of their own modules run them (tests/test_serve.py, tests/test_viz_*.py).
NEVER_ENDS = {"grav-design serve": "a server that runs until stopped", "grav-design view": "opens a window"}


def snippets(page: Path) -> list[tuple[str, str, int]]:
    """(kind "sh" | "py", code, line number) of a page, in document order."""
    lines = page.read_text(encoding="utf-8").splitlines()
    out: list[tuple[str, str, int]] = []
    guide = page.name in GUIDE_PAGES
    para: list[str] = []
    para_start = 0
    skip_next = False

    def flush() -> None:
        # inline commands of a paragraph of the guide (table rows name commands, they are not snippets)
        nonlocal para
        if guide and para:
            for cmd in re.findall(r"`(grav-design [^`]+)`", " ".join(x.strip() for x in para)):
                if not any(cmd == k or cmd.startswith(k + " ") for k in NEVER_ENDS):
                    out.append(("sh", cmd + "\n", para_start))
        para = []

    i = 0
    while i < len(lines):
        line = lines[i]
        m = re.match(r"^(\s*)```(\w*)\s*$", line)
        if m:
            flush()
            lang, start, body = m.group(2).lower(), i + 1, []
            i += 1
            while i < len(lines) and not re.match(r"^\s*```\s*$", lines[i]):
                body.append(lines[i][len(m.group(1)) :])
                i += 1
            kind = {"bash": "sh", "sh": "sh", "shell": "sh", "python": "py"}.get(lang)
            if kind and not skip_next:
                out.append((kind, "\n".join(body) + "\n", start))
            skip_next = False
            i += 1
            continue
        if SKIP.search(line):
            flush()
            skip_next = True
            i += 1
            continue
        if (
            line.startswith("    ")
            and (i == 0 or not lines[i - 1].strip())
            and re.match(r"^    (grav-design|python|pip) ", line)
        ):
            flush()
            start, body = i + 1, []
            while i < len(lines) and lines[i].startswith("    "):
                body.append(lines[i][4:])
                i += 1
            if not skip_next:
                out.append(("sh", "\n".join(body) + "\n", start))
            skip_next = False
            continue
        if not line.strip() or line.lstrip().startswith("|"):
            flush()
        else:
            if not para:
                para_start = i + 1
            para.append(line)
            skip_next = False
        i += 1
    flush()
    return out


def _runnable(code: str) -> str:
    """The code without setup lines (and shell line continuations joined)."""
    return "\n".join(ln for ln in code.replace("\\\n", " ").splitlines() if not SETUP.match(ln)) + "\n"


#: Characters that make a command line need bash (pipes, redirects, globs, variables, ...).
SHELL_SYNTAX = set("|&;<>()$`\\*?[]{}~!")

#: Runs plain ``grav-design ...`` lines one after another in one process, through the console
#: script's entry point (grav_design.cli:main), so the Python start-up is paid once per run of
#: such lines, not once per line; stops at the first non-zero exit code, naming the line.
CLI_RUNNER = """
import shlex, sys
from grav_design.cli import main
for line in sys.argv[1:]:
    try:
        code = main(shlex.split(line, comments=True)[1:])
    except SystemExit as exc:
        code = exc.code
    if code not in (0, None):
        print(f"exit code {code} from: {line}", file=sys.stderr)
        sys.exit(code if isinstance(code, int) else 1)
"""


def cli_lines(code: str) -> list[str] | None:
    """The command lines of a shell block made only of plain ``grav-design`` commands (comments
    and blank lines dropped), or None when the block needs bash."""
    out = []
    for ln in code.splitlines():
        words = shlex.split(ln, comments=True)
        if not words:
            continue
        if words[0] != "grav-design" or SHELL_SYNTAX & set(ln.split(" #")[0]):
            return None
        out.append(ln.strip())
    return out or None


def run_page(page: Path, folder: Path, demo=None) -> None:
    """Run the page's snippets in ``folder``. ``demo``: the session's run of
    :data:`tests.conftest.DEMO_COMMAND` (folder, exit code, stdout, stderr); a snippet that is
    that command (:func:`is_demo_command`) takes a copy of its output folder instead of
    running it again.
    Consecutive plain ``grav-design`` commands run in one process (:data:`CLI_RUNNER`); any
    other shell block runs in bash, a Python block in this Python."""
    (folder / "examples").symlink_to(REPO / "examples")
    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    env["MPLBACKEND"] = "Agg"
    steps: list[list] = []  # [kind "cli" | "sh" | "py" | "demo", code or command lines, first line]
    for kind, code, line in snippets(page):
        code = _runnable(code)
        if not code.strip():
            continue
        for ln in code.splitlines():  # a block that starts a server would hang the test: say so
            starts = [k2 for k2 in NEVER_ENDS if ln.strip() == k2 or ln.strip().startswith(k2 + " ")]
            assert not starts, (
                f"{page.relative_to(REPO)} line {line}: the block runs '{starts[0]}' "
                f"({NEVER_ENDS[starts[0]]}); mark it <!-- not run: REASON -->"
            )
        lines = cli_lines(code) if kind == "sh" else None
        if demo is not None and kind == "sh" and is_demo_command(code):
            steps.append(["demo", code, line])
        elif lines and steps and steps[-1][0] == "cli":
            steps[-1][1] += lines
        elif lines:
            steps.append(["cli", lines, line])
        else:
            steps.append([kind, code, line])
    for kind, code, line in steps:
        if kind == "demo":
            out, rc, _, stderr = demo
            assert rc == 0, (
                f"{page.relative_to(REPO)} line {line}: '{DEMO_COMMAND}' failed with code {rc}\n{stderr[-3000:]}"
            )
            shutil.copytree(out, folder / "demo-out", dirs_exist_ok=True)  # a second run writes the same files
            continue
        if kind == "cli":
            cmd, code = [sys.executable, "-c", CLI_RUNNER, *code], "\n".join(code) + "\n"
        elif kind == "sh":
            cmd = ["bash", "-e", "-o", "pipefail", "-c", code]
        else:
            cmd = [sys.executable, "-c", code]
        res = subprocess.run(cmd, cwd=folder, env=env, capture_output=True, text=True, timeout=900)
        assert res.returncode == 0, (
            f"{page.relative_to(REPO)} line {line}: snippet failed with code "
            f"{res.returncode}\n--- snippet\n{code}--- stderr\n{res.stderr[-3000:]}"
        )


def test_snippet_extraction(tmp_path):
    page = tmp_path / "index.md"
    page.write_text(
        "Run `grav-design info a.grav.npz` then\n\n    grav-design demo --out d\n    pip install -e .\n\n"
        "```bash\ngrav-design hand show adult-male-50 \\\n    --json\n```\n\n<!-- not run: a cluster -->\n"
        "```bash\ngrav-design batch s.yaml --scheduler tcp://x:1\n```\n```python\nprint(1)\n```\n"
        "```yaml\na: 1\n```\n"
    )
    got = [(k, _runnable(c)) for k, c, _ in snippets(page)]
    assert got == [
        ("sh", "grav-design info a.grav.npz\n"),
        ("sh", "grav-design demo --out d\n"),
        ("sh", "grav-design hand show adult-male-50      --json\n"),
        ("py", "print(1)\n"),
    ]
    # plain grav-design lines run in one process; anything bash must do stays with bash
    assert cli_lines("grav-design info a.grav.npz   # a comment\n\ngrav-design objects list\n") == [
        "grav-design info a.grav.npz   # a comment",
        "grav-design objects list",
    ]
    for needs_bash in (
        "grav-design info a.grav.npz | head",
        "grav-design batch *.yaml",
        "ls\n",
        "grav-design x > y",
        "grav-design a && grav-design b",
        "OUT=x grav-design info $OUT",
    ):
        assert cli_lines(needs_bash) is None, needs_bash


def test_the_cli_runner_stops_at_a_failing_command(tmp_path):
    res = subprocess.run(
        [
            sys.executable,
            "-c",
            CLI_RUNNER,
            "grav-design objects list",
            "grav-design info nothing.grav.npz",
            "grav-design objects list",
        ],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert res.returncode == 2
    assert res.stderr.strip().splitlines()[-1] == "exit code 2 from: grav-design info nothing.grav.npz"
    assert res.stdout.count("built-in objects") == 1  # the first listing only: the third command did not run


def is_demo_command(code: str) -> bool:
    """The snippet is :data:`tests.conftest.DEMO_COMMAND`, written out or with the ``--out``
    left at its default (the demo's default folder is ``demo-out``:
    ``test_the_demo_default_folder_is_the_demo_commands``)."""
    return _runnable(code).strip() in (DEMO_COMMAND, "grav-design demo")


def _runs_the_demo(page: Path) -> bool:
    return any(kind == "sh" and is_demo_command(code) for kind, code, _ in snippets(page))


def test_the_demo_default_folder_is_the_demo_commands():
    import inspect

    import typer.models

    from grav_design.cli.demo_cmd import demo_cmd

    out = inspect.signature(demo_cmd).parameters["out"].default
    assert isinstance(out, typer.models.OptionInfo) and Path(out.default) == Path(DEMO_COMMAND.split("--out ")[1])
    assert is_demo_command("grav-design demo\n") and is_demo_command(DEMO_COMMAND + "\n")
    assert not is_demo_command("grav-design demo --out elsewhere\n")


@pytest.mark.parametrize(
    "page",
    [pytest.param(p, marks=pytest.mark.xdist_group("demo")) if _runs_the_demo(p) else p for p in PAGES],
    ids=[p.name for p in PAGES],
)
def test_every_snippet_runs_as_written(page, tmp_path, request):
    if not snippets(page):
        pytest.skip(f"{page.name} has no runnable snippet")
    run_page(page, tmp_path, request.getfixturevalue("demo_cli") if _runs_the_demo(page) else None)
