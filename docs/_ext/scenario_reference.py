"""Sphinx extension: the generated reference pages, written when the build starts.

- ``reference/scenario.md``: every scenario key, from the schema
  (:func:`drake_vs.app.scenario.reference.markdown`);
- ``reference/campaign.md``: the campaign file's keys and metrics, from
  :mod:`drake_vs.app.campaign.schema`;
- ``reference/cli.md``: every command and option, from the argument parser
  (:func:`drake_vs.app.cli.build_parser`);
- ``reference/api/<layer>.md``: the API of each layer of the package, one ``automodule`` per
  module, in ``eval-rst`` (docstrings are reST) (the modules found by walking the package, so a new module is documented).

The files are generated (not in git); a file is rewritten only when its text changes, so an
incremental build stays incremental."""
import argparse
import importlib
import os
import pkgutil
import re

LAYERS = [("drake_vs", "The package's top level: the Python API of a run"),
          ("drake_vs.core", "numpy math: features, interaction matrices, laws, gains, inverses"),
          ("drake_vs.core.features", "one module per feature: its value and interaction matrix"),
          ("drake_vs.perception", "images to measurements: rendering helpers, detection, pose"),
          ("drake_vs.systems", "the Drake LeafSystems"),
          ("drake_vs.diagrams", "the Drake diagrams: station, servo, eye-in-hand, photometric"),
          ("drake_vs.app", "the command line, scenarios, outputs"),
          ("drake_vs.app.scenario", "scenario files: schema, loader, ranges"),
          ("drake_vs.app.output", "what a run writes"),
          ("drake_vs.app.campaign", "Monte Carlo campaigns"),
          ("drake_vs.app.replay", "replay of recorded images")]


def _write(path: str, text: str) -> None:
    if os.path.exists(path):
        with open(path, encoding="utf-8") as f:
            if f.read() == text:
                return
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w", encoding="utf-8") as f:
        f.write(text)


def modules(package: str) -> list[str]:
    """The modules directly in ``package`` (not its subpackages), sorted."""
    pkg = importlib.import_module(package)
    if package == "drake_vs.models" or not hasattr(pkg, "__path__"):
        return []
    return sorted(f"{package}.{m.name}" for m in pkgutil.iter_modules(pkg.__path__)
                  if not m.ispkg and not m.name.startswith("_"))


def api_page(package: str, summary: str) -> str:
    lines = [f"# `{package}`", "", summary + ".", ""]
    pkg = importlib.import_module(package)
    if package != "drake_vs" and (pkg.__doc__ or "").strip():
        lines += ["```{eval-rst}", ".. automodule:: " + package, "   :no-members:", "```", ""]
    for name in modules(package):
        lines += [f"## `{name}`", "", "```{eval-rst}", ".. automodule:: " + name, "   :members:", "```", ""]
    return "\n".join(lines)


def campaign_page() -> str:
    from drake_vs.app.campaign import schema
    from drake_vs.app.scenario.reference import _md_text
    lines = ["# Campaign reference", "",
             "A campaign file's keys, from `drake_vs/app/campaign/schema.py` (generated when the",
             "documentation is built).", "", _md_text(schema.__doc__.split("\n", 1)[1].strip()), "",
             "## Keys", "", "A campaign accepts: " + ", ".join(f"`{k}`" for k in schema._KEYS) + ".", "",
             "## Metrics", "",
             "The per-run figures `metrics:` may keep (`run`, `cell`, the varied parameters and",
             "`seed` are always kept):", ""]
    lines += [f"- `{m}`" for m in schema.METRICS]
    lines += ["", "Bounded metrics a `success:` criterion may name: "
              + ", ".join(f"`{m}`" for m in schema.SUCCESS_METRICS) + "."]
    return "\n".join(lines) + "\n"


CLI_INTRO = """# Command-line reference

Generated from `drake-vs`'s argument parser (`drake_vs.app.cli.build_parser`) when the
documentation is built: every command, its usage and its options.

Exit codes: 0 converged (or done), 1 not converged, 2 bad input or a missing extra,
3 diverged or the target lost, 4 not detected, 5 wall time exceeded, 6 an internal error
(a defect of ours: please report it), 7 a robot limit exceeded, 130 interrupted.
"""


def _subcommands(parser: argparse.ArgumentParser):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help for a in action._choices_actions}
            for name, sub in action.choices.items():
                yield name, sub, helps.get(name)


def _option_row(action: argparse.Action) -> str:
    if action.option_strings:
        names = ", ".join(action.option_strings)
        if action.nargs != 0:
            names += " " + (action.metavar or action.dest.upper())
    else:
        names = action.metavar or action.dest
    default = "" if action.default in (None, False, argparse.SUPPRESS, []) or action.nargs == 0 \
        else f"`{action.default}`"
    choices = f" (one of {', '.join(map(str, action.choices))})" if action.choices and not \
        isinstance(action, argparse._SubParsersAction) else ""
    text = " ".join((action.help or "").split()).replace("|", "\\|") + choices
    return f"| `{names}` | {default} | {text} |"


def cli_page(parser: argparse.ArgumentParser, title: str = "drake-vs", depth: int = 2) -> str:
    lines = [] if depth > 2 else [CLI_INTRO]
    for name, sub, help_text in _subcommands(parser):
        full = f"{title} {name}"
        lines += ["", "#" * depth + f" `{full}`", ""]
        if help_text:
            lines += [help_text[0].upper() + help_text[1:] + ".", ""]
        if sub.description:
            lines += [" ".join(sub.description.split()), ""]
        lines += ["```text", sub.format_usage().strip(), "```", ""]
        rows = [_option_row(a) for a in sub._actions
                if not isinstance(a, (argparse._HelpAction, argparse._SubParsersAction))]
        if rows:
            lines += ["| argument | default | |", "|---|---|---|"] + rows + [""]
        if sub.epilog:
            lines += [" ".join(sub.epilog.split()), ""]
        lines.append(cli_page(sub, full, depth + 1))
    return "\n".join(lines)


def generate(app) -> None:
    from drake_vs.app.scenario.reference import markdown
    ref = os.path.join(app.srcdir, "reference")
    _write(os.path.join(ref, "scenario.md"), markdown())
    _write(os.path.join(ref, "campaign.md"), campaign_page())
    from drake_vs.app.cli import build_parser
    columns = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = "100"          # argparse wraps usage to the terminal: the page must not
    try:
        _write(os.path.join(ref, "cli.md"), cli_page(build_parser()).rstrip() + "\n")
    finally:
        if columns is None:
            os.environ.pop("COLUMNS")
        else:
            os.environ["COLUMNS"] = columns
    for package, summary in LAYERS:
        _write(os.path.join(ref, "api", package + ".md"), api_page(package, summary))


_LITERAL = re.compile(r"(``.+?``|`[^`]+`)")


def plain_bars(app, what, name, obj, options, lines) -> None:
    """Docstrings write norms and absolute values as plain text (``|e|``, ``||s - s*||``):
    outside literals a bar is escaped, where reST would read a substitution reference; a
    reST table (a line of ``=`` or ``+--``) is left as written."""
    if any(line.lstrip().startswith(("===", "+-")) for line in lines):
        return
    for i, line in enumerate(lines):
        parts = _LITERAL.split(line)
        lines[i] = "".join(p if k % 2 else p.replace("|", "\\|") for k, p in enumerate(parts))


def setup(app):
    app.connect("builder-inited", generate)
    app.connect("autodoc-process-docstring", plain_bars)
    return {"version": "1.0", "parallel_read_safe": True}
