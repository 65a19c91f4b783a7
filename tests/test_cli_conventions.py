"""CLI conventions every command keeps: one meaning per short option, tables that never cut values."""

from __future__ import annotations

import typer

from grav_design.cli import app


def _commands():
    """(command path, click command) for every leaf command of the app."""
    root = typer.main.get_command(app)
    stack = [("grav-design", root)]
    while stack:
        path, cmd = stack.pop()
        subs = getattr(cmd, "commands", None)
        if subs:
            stack += [(f"{path} {name}", sub) for name, sub in subs.items()]
        else:
            yield path, cmd


def test_short_options_mean_one_thing_everywhere():
    meaning: dict[str, set[str]] = {}
    where: dict[str, list[str]] = {}
    with_out = []
    for path, cmd in _commands():
        for p in cmd.params:
            opts = list(getattr(p, "opts", []))
            longs = [o for o in opts if o.startswith("--")]
            shorts = [o for o in opts if not o.startswith("--") and o.startswith("-")]
            for s in shorts:
                meaning.setdefault(s, set()).update(longs)
                where.setdefault(s, []).append(path)
            if "--out" in longs:
                with_out.append((path, "-o" in shorts))
    assert with_out, "no command has --out"
    assert all(has for _, has in with_out), [p for p, has in with_out if not has]  # -o = --out everywhere
    assert meaning["-o"] == {"--out"}
    for s, longs in meaning.items():
        assert len(longs) == 1, f"{s} means {sorted(longs)} in {where[s]}"


def test_tables_fold_instead_of_cutting_values(capsys):
    import io

    from rich.console import Console
    from rich.table import Table

    from grav_design.cli import main
    from grav_design.cli._tables import fold
    from grav_design.grasp.templates import TEMPLATES

    assert main(["templates", "list"]) == 0  # piped: wide, one row per line, every name whole
    out = capsys.readouterr().out
    assert "…" not in out
    for name in TEMPLATES:
        assert name in out
    # a narrow terminal: the same table folds, never cuts; the names column stays whole
    t = Table(title="narrow")
    for col in ("name", "position mm", "cost deg"):
        t.add_column(col, no_wrap=True)
    t.add_row("index_finger_extension", "123.456, -78.901, 234.567", "123456.789")
    buf = io.StringIO()
    Console(file=buf, width=44, force_terminal=False).print(fold(t))
    text = buf.getvalue()
    assert "…" not in text and "index_finger_extension" in text
    squeezed = "".join(ch for ch in text if ch not in " │┃┏┓┗┛━─┡┩╇┳┻╋┃\n")
    for piece in ("123456.789", "234.567", "-78.901"):
        assert all(c in squeezed for c in piece)
    # unfolded, rich would cut them: the test can fail
    t2 = Table(title="narrow")
    for col in ("name", "position mm", "cost deg"):
        t2.add_column(col, no_wrap=True)
    t2.add_row("index_finger_extension", "123.456, -78.901, 234.567", "123456.789")
    buf2 = io.StringIO()
    Console(file=buf2, width=44, force_terminal=False).print(t2)
    assert "…" in buf2.getvalue()
