"""The Typer app of ``grav-design``, built whole or with its command modules imported on demand.

``grav_design.cli.app`` is the whole app (every command module registered; tests and
docs/make_cli_reference.py walk it). The console script (:func:`grav_design.cli.main`) runs
:func:`lazy_app` instead: its root lists every command from :data:`COMMANDS` (name, module, the
first paragraph of the help) and imports a command's module only when that command is invoked,
so ``grav-design simulate ...`` imports ``simulate_cmds`` and no other command module, and
``grav-design --help`` imports none. tests/test_startup.py checks that the table matches the whole
app and that both print the same help; docs/cli.md is generated through the lazy root.

Typer's rich help stays, but its module ``typer.rich_utils`` is imported without
``rich.markdown`` (markdown-it-py, pygments) and ``rich.traceback`` (pygments, rich.pretty,
attrs), which it imports at its top for Markdown help texts and pretty tracebacks; this app uses
neither (rich markup, pretty exceptions off), and they were more than half of ``grav-design
--help``. Should anything use them, the real classes are imported then (:class:`_Deferred`).
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
from typing import Any

import typer
from typer.core import TyperCommand, TyperGroup

from grav_design.cli._common import _finite_numbers, run_app

HELP = "Grasp Interaction Volumes: what a hand holding a tool can still reach, and where to put the buttons."

#: the command modules, in registration order (the order of ``grav-design --help``)
MODULES = (
    "demo_cmd",
    "hand_cmds",
    "objects_cmds",
    "grasp_cmds",
    "simulate_cmds",
    "stability_cmds",
    "grav_cmds",
    "analysis_cmds",
    "layout_cmds",
    "viz_cmds",
    "batch_cmds",
    "dataset_cmds",
    "serve_cmds",
)

#: (command, module registering it, first paragraph of its help), in the order of ``--help``
#: (Typer lists a Typer's commands before its groups); tests/test_startup.py keeps it equal to the app
COMMANDS: tuple[tuple[str, str, str], ...] = (
    ("demo", "demo_cmd", "Cooking-assistant demo: knife (healthy and injured index), fork and pitcher; four widgets."),
    (
        "grasp",
        "grasp_cmds",
        "Make a grasp: a template at a grasp frame, a fit to tracked joints, joint angles, a YCB-Affordance "
        "record, or another grasp for another hand (--like).",
    ),
    (
        "simulate",
        "simulate_cmds",
        "Simulate the Grasp Interaction Volume of a grasp (flood fill over each free finger's joints).",
    ),
    (
        "stability",
        "stability_cmds",
        "Which fingers the grip needs (the object falls or slips without them) and which can leave.",
    ),
    ("info", "grav_cmds", "Summarise a GraV file: points, step, backend, per-finger counts, cost range, volume."),
    ("convert", "grav_cmds", "Export a GraV to CSV, PLY (binary, for Unity/Pcx), OBJ or GLB."),
    (
        "scale",
        "grav_cmds",
        "Scale a GraV about the wrist (explore other hand sizes); the factor is kept in the metadata.",
    ),
    (
        "analyze",
        "analysis_cmds",
        "Boundaries (motion, object), opportunistic haptic patches and reach metrics of a GraV.",
    ),
    (
        "compare",
        "analysis_cmds",
        "Compare GraVs (hand, grasp or object axis): volume and haptic-area deltas, Jaccard, cost shift.",
    ),
    (
        "layout",
        "layout_cmds",
        "Place the widgets inside the GraV: MILP (HiGHS) on cost, spacing, rest clearance and order.",
    ),
    ("render", "viz_cmds", "Render a GraV (with object, hand, analysis and widgets) to a PNG, headless."),
    (
        "report",
        "viz_cmds",
        "Write an interactive HTML report: rotatable scene, finger toggles, cost bands, widgets, metrics.",
    ),
    ("view", "viz_cmds", "Open the GraV in an open3d window (needs a display; otherwise use render or report)."),
    (
        "batch",
        "batch_cmds",
        "Run every object x grasp x hand job of SPEC (or its jobs list) into OUT; a rerun resumes where it stopped.",
    ),
    (
        "serve",
        "serve_cmds",
        "Serve the design page and the JSON requests (simulate, widget, layout, export) until Ctrl-C.",
    ),
    (
        "hand",
        "hand_cmds",
        "Anthropometric hands: show a preset or hand file, make variants (amputation, limited RoM, arthritis, "
        "size, side).",
    ),
    (
        "objects",
        "objects_cmds",
        "Objects to hold: the built-in catalogue and mesh files (OBJ, STL, PLY, GLB, GLTF, OFF).",
    ),
    ("templates", "grasp_cmds", "Grasp templates of the Feix GRASP taxonomy (names, numbers, roles of the fingers)."),
    ("dataset", "dataset_cmds", "GraV datasets from annotated grasps."),
)
_MODULE_OF = {name: module for name, module, _ in COMMANDS}


def _typer(**kwargs: Any) -> typer.Typer:
    """A Typer with the settings of the root (the commands registered on it are built the same way)."""
    return typer.Typer(
        name="grav-design",
        help=HELP,
        no_args_is_help=True,
        add_completion=False,
        pretty_exceptions_enable=False,
        **kwargs,
    )


def _root(
    no_cache: bool = typer.Option(
        False,
        "--no-cache",
        help="Do not read or write the on-disk cache (object distance grids, built-in objects, "
        "template grasps; also GRAV_DESIGN_CACHE=off; GRAV_DESIGN_CACHE=FOLDER moves it).",
    ),
) -> None:
    """Grasp Interaction Volumes: what a hand holding a tool can still reach, and where to put the buttons."""
    if no_cache:
        from grav_design.cache import disable  # lazy: numpy; keeps grav-design --help fast

        disable()


def _register(app: typer.Typer, module: str) -> None:
    importlib.import_module(f"grav_design.cli.{module}").register(app)


def build_app() -> typer.Typer:
    """The whole Typer app: every command family registered."""
    _light_rich_help()
    app = _typer()
    app.callback()(_root)
    for module in MODULES:
        _register(app, module)
    return app


class _Unloaded(TyperCommand):
    """A command whose module is not imported yet: its name and help, for the root's ``--help``."""


class LazyGroup(TyperGroup):
    """The root group of :func:`lazy_app`: every command of :data:`COMMANDS`, each module imported
    when one of its commands is invoked (its help listing needs only the table)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._listing = False
        for name, _module, help_text in COMMANDS:
            self.commands.setdefault(name, _Unloaded(name, help=help_text))

    def format_help(self, ctx: Any, formatter: Any) -> None:
        self._listing = True  # the help lists the commands: names and first paragraphs suffice
        try:
            super().format_help(ctx, formatter)
        finally:
            self._listing = False

    def get_command(self, ctx: Any, cmd_name: str) -> Any:
        cmd = self.commands.get(cmd_name)
        if isinstance(cmd, _Unloaded) and not self._listing:
            sub = _typer()
            _register(sub, _MODULE_OF[cmd_name])
            for name, loaded in typer.main.get_group(sub).commands.items():
                _finite_numbers(loaded)
                self.commands[name] = loaded  # keeps the key's place, so the order of --help
            cmd = self.commands.get(cmd_name)
        return cmd


def lazy_app() -> typer.Typer:
    """The app of the console script: the root with :class:`LazyGroup` (no command module imported)."""
    _light_rich_help()
    app = _typer(cls=LazyGroup)
    app.callback()(_root)
    return app


def run(argv: list[str]) -> int:
    """Run one command line through :func:`lazy_app`; the exit code."""
    return run_app(lazy_app(), argv)


class _DeferredMarkdown:
    """``typer.rich_utils.Markdown`` until it is used (a Markdown help text): the real class then."""

    def __new__(cls, *args: Any, **kwargs: Any) -> Any:
        from rich.markdown import Markdown  # lazy: markdown-it-py and pygments, for Markdown help texts only

        return Markdown(*args, **kwargs)


class _DeferredTraceback:
    """``typer.rich_utils.Traceback`` until it is used (a pretty traceback): the real class then."""

    def __new__(cls, *args: Any, **kwargs: Any) -> Any:
        from rich.traceback import Traceback  # lazy: pygments, rich.pretty; pretty tracebacks only

        return Traceback(*args, **kwargs)

    @classmethod
    def from_exception(cls, *args: Any, **kwargs: Any) -> Any:
        from rich.traceback import Traceback  # lazy: as above

        return Traceback.from_exception(*args, **kwargs)


_DEFERRED = {"rich.markdown": ("Markdown", _DeferredMarkdown), "rich.traceback": ("Traceback", _DeferredTraceback)}


class _StubbedLoader(importlib.abc.Loader):
    """Runs ``typer.rich_utils`` with stand-ins for rich.markdown and rich.traceback in sys.modules,
    removed again afterwards (a later ``import rich.markdown`` gets the real module). Should the
    module want more of them than the stand-ins have, it is run again with the real modules."""

    def __init__(self, real: Any) -> None:
        self.real = real

    def create_module(self, spec: Any) -> Any:
        return self.real.create_module(spec)

    def exec_module(self, module: Any) -> None:
        stubs = {}
        for name, (attr, cls) in _DEFERRED.items():
            if name not in sys.modules:
                stubs[name] = type(sys)(name, "a stand-in while typer.rich_utils is imported")
                setattr(stubs[name], attr, cls)
        sys.modules.update(stubs)
        try:
            self.real.exec_module(module)
        except ImportError:
            self._unstub(stubs)
            stubs = {}
            self.real.exec_module(module)
        finally:
            self._unstub(stubs)

    @staticmethod
    def _unstub(stubs: dict[str, Any]) -> None:
        for name, stub in stubs.items():
            if sys.modules.get(name) is stub:
                del sys.modules[name]


class _LightRichUtilsFinder(importlib.abc.MetaPathFinder):
    """Finds ``typer.rich_utils`` (imported by Typer when it prints a help) and hands it to :class:`_StubbedLoader`."""

    def find_spec(self, fullname: str, path: Any, target: Any = None) -> Any:
        if fullname != "typer.rich_utils":
            return None
        spec = importlib.machinery.PathFinder.find_spec(fullname, path)
        if spec is None or spec.loader is None:
            return None
        spec.loader = _StubbedLoader(spec.loader)
        return spec


def _light_rich_help() -> None:
    """Install :class:`_LightRichUtilsFinder` once, unless ``typer.rich_utils`` is already imported."""
    if "typer.rich_utils" in sys.modules or any(isinstance(f, _LightRichUtilsFinder) for f in sys.meta_path):
        return
    sys.meta_path.insert(0, _LightRichUtilsFinder())
