"""Campaign files: a base scenario, the parameters to vary by key path, and a master seed.

A campaign is a YAML mapping::

    name: convergence_domain
    scenario: ibvs_four_points.yaml          # relative to the campaign file
    set: [stop.pixel_error_threshold=0.5]    # --set items for every run (before the parameters)
    master_seed: 1
    repeats: 1                               # runs per grid cell
    parameters:                              # scenario key path -> distribution
      initial.theta_u_deg[2]: !Grid {start: 0, stop: 180, num: 7}
      servo.scheme: !Grid {values: ["!Ibvs {}", "!Pbvs {}"]}
      servo.gain.value: !Uniform {low: 0.5, high: 2.0}
      platform.feature_noise_px: !Normal {mean: 0.5, std: 0.1, low: 0.0}
    seed_keys: [platform.noise_seed]         # set to each run's own seed
    metrics: [status, steps_to_threshold, final_pixel_error_norm]   # default: all
    batch_size: 8                            # runs per task sent to a worker (null: 8
                                             # free-flying, 1 robot, 10 000 on the fast path)
    fast_path: true                          # free-flying IBVS: the batched stepper (see
                                             # drake_vs.app.campaign.fast); false: the diagram
    paired: false                            # true: every grid cell draws the same values
                                             # (start k of each method is the same start)
    success: {final_position_error: 0.01, final_rotation_error_deg: 1.0}
                                             # a run succeeds when each metric is at most its
                                             # bound (default: status converged)

Paths: ``scenario`` and the paths the ``set:`` items and the grid / choice values give (a
texture, a model folder) are relative to the campaign file's folder (then the working
folder), made absolute when the campaign is read; the base scenario's own, to its folder
(:func:`drake_vs.app.scenario.loader.resolve_path`).

Key paths are those of ``drake-vs run --set`` (``a.b.c``, ``a.b[i]`` for one element of a
list the scenario file writes out).  A ``!Grid`` is ``{start, stop, num}`` (``num`` evenly
spaced numbers, both ends included) or ``{values: [...]}``; a string value is YAML text
(``"!Pbvs {}"`` switches the scheme).  The runs are the Cartesian product of the grids, in
file order, each cell ``repeats`` times; ``!Uniform``, ``!Normal`` (optionally clipped to
``[low, high]``) and ``!Choice {values}`` are drawn per run.

Seeds: run i draws its random parameters, and its ``seed_keys`` value, from
``numpy.random.SeedSequence(master_seed, spawn_key=(i,))``, so a run's parameters depend on
its index only, never on which worker ran it or in which order.  ``paired: true`` draws
from ``spawn_key=(i % repeats,)``: the k-th run of every grid cell gets the same draws and
the same seed (common random numbers), so the cells -- e.g. the methods of a protocol --
are compared on the same starts.

Success: by default a run succeeds when its status is ``converged`` (the scenario's stop
rule).  ``success: {metric: bound, ...}`` replaces that by a protocol's own criterion on the
final figures (e.g. the look-at protocol's final pose error below 1 cm and 1 deg): a run
that ran succeeds when each named metric is finite and at most its bound, whatever its
status; the metrics named are kept in the rows.
"""
from __future__ import annotations

import dataclasses
import math
import os
import reprlib
import typing

import numpy as np
import yaml

from drake_vs.app.errors import ScenarioError
from drake_vs.app.scenario import Tagged, parse_scenario, read_tree
from drake_vs.app.scenario.loader import apply_override, resolve_override, resolve_tree_paths, source_folder

#: the per-run numbers a campaign can keep (``metrics:``); ``run``, ``cell``, the varied
#: parameters and ``seed`` are always kept
METRICS = ("status", "converged", "steps", "steps_to_threshold", "final_error_norm",
           "final_pixel_error_norm", "final_true_pixel_error_norm", "final_position_error",
           "final_rotation_error_deg", "max_retreat", "min_border_distance_px", "time_to_threshold",
           "camera_path_length", "max_camera_excursion", "max_camera_rotation_deg", "max_feature_excursion_px",
           "max_condition_number",
           "initial_image_error_rms", "final_image_error_rms",
           "peak_velocity_ratio", "peak_acceleration_ratio", "peak_torque_ratio",
           "message", "wall_time_s")
MAX_RUNS = 10_000_000
MAX_BATCH = 100_000
MAX_GRID_POINTS = 100_000
#: runs per task when ``batch_size`` is null: free-flying diagrams (well under a second
#: each), robot diagrams (seconds each: one per task keeps both workers busy to the end),
#: the fast path
DIAGRAM_BATCH, ROBOT_BATCH, FAST_BATCH = 8, 1, 10_000
#: elements (list items and scalars, counted through nesting) of one grid or choice value:
#: YAML anchors nest a 589-byte file into a value of gigabytes
MAX_VALUE_ELEMENTS = 10_000
#: characters of a value or a message echoed in an error (the rest is cut, saying so)
ECHO_LIMIT = 300
_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxlist, _REPR.maxdict, _REPR.maxlong = 3, 8, 8, 60
_REPR.maxstring = _REPR.maxother = ECHO_LIMIT


def cut(text: str, limit: int = ECHO_LIMIT) -> str:
    """``text``, or its first ``limit`` characters saying how long it was."""
    return text if len(text) <= limit else f"{text[:limit]}... (cut: {len(text)} characters)"


def echo(v) -> str:
    """A short ``repr`` of a value from a campaign file (nesting and lengths bounded by
    :mod:`reprlib`, then cut at :data:`ECHO_LIMIT` characters): never the whole of an
    anchor-nested value."""
    text = _REPR.repr(v)
    return text if len(text) <= ECHO_LIMIT else f"{text[:ECHO_LIMIT]}... (cut)"


def _elements(v, limit: int) -> int:
    """Elements of ``v`` counted through lists and mappings, stopping past ``limit``."""
    n, stack = 0, [v]
    while stack and n <= limit:
        x = stack.pop()
        n += 1
        if isinstance(x, list):
            stack.extend(x)
        elif isinstance(x, dict):
            stack.extend(x.values())
    return n


@dataclasses.dataclass(frozen=True)
class Grid:
    """Grid points: ``values`` (numbers, or YAML text for any other value) and, optionally,
    a ``labels`` entry per value (what the results, the summary and the plots show)."""
    values: tuple
    labels: tuple | None = None


@dataclasses.dataclass(frozen=True)
class Uniform:
    low: float
    high: float


@dataclasses.dataclass(frozen=True)
class Normal:
    mean: float
    std: float
    low: float = -math.inf
    high: float = math.inf


@dataclasses.dataclass(frozen=True)
class Choice:
    values: tuple


Distribution = typing.Union[Grid, Uniform, Normal, Choice]


@dataclasses.dataclass(frozen=True)
class Campaign:
    name: str
    scenario_path: str                     # absolute
    scenario_text: str
    master_seed: int
    repeats: int
    parameters: dict                       # key path -> Distribution, in file order
    seed_keys: tuple
    metrics: tuple
    fixed: tuple                           # the ``set:`` items, applied first
    batch_size: int | None                 # None: by the path (DIAGRAM_BATCH, FAST_BATCH)
    fast_path: bool
    text: str                              # the campaign file, as read (resume checks it)
    metrics_explicit: bool = True          # False: ``metrics:`` not given (all, NaN where a path has none)
    paired: bool = False                   # draws by start index (i % repeats), not by run
    success: tuple = ()                    # ((metric, bound), ...); empty: status converged
    repeats_override: int | None = None    # ``drake-vs campaign --repeats`` (part of the hash)
    only: tuple = ()                       # ``drake-vs campaign --only``: the grid labels run (all: empty)

    @property
    def grids(self) -> list[tuple[str, Grid]]:
        return [(k, d) for k, d in self.parameters.items() if isinstance(d, Grid)]

    @property
    def n_cells(self) -> int:
        return math.prod(len(d.values) for _, d in self.grids)

    @property
    def n_runs(self) -> int:
        return self.n_cells * self.repeats

    def cell_labels(self, cell: int) -> tuple:
        """What the rows hold for grid cell ``cell``'s grid values (labels, numbers or text)."""
        values = self.run_parameters(cell * self.repeats)[1]
        return tuple(self.column_value(k, values[k]) for k, _ in self.grids)

    @property
    def cells(self) -> list[int]:
        """The grid cells run: every cell, or those with an ``only`` label among their values."""
        if not self.only:
            return list(range(self.n_cells))
        return [j for j in range(self.n_cells) if set(map(str, self.cell_labels(j))) & set(self.only)]

    def run_indices(self) -> list[int]:
        """The runs of :attr:`cells`, in index order (their draws are the whole campaign's)."""
        return [j * self.repeats + k for j in self.cells for k in range(self.repeats)]

    @property
    def n_selected(self) -> int:
        return len(self.cells) * self.repeats

    def run_seed_sequence(self, i: int) -> np.random.SeedSequence:
        return np.random.SeedSequence(self.master_seed, spawn_key=(i % self.repeats if self.paired else i,))

    def run_parameters(self, i: int) -> tuple[int, dict, int]:
        """Run ``i``'s grid cell, its parameter values (key path -> value) and its seed."""
        if not 0 <= i < self.n_runs:
            raise IndexError(f"run {i} of {self.n_runs}")
        cell = i // self.repeats
        values: dict = {}
        rest = cell
        grids = self.grids
        for key, grid in reversed(grids):           # the last grid varies fastest
            rest, j = divmod(rest, len(grid.values))
            values[key] = grid.values[j]
        rng = np.random.default_rng(self.run_seed_sequence(i))
        seed = int(self.run_seed_sequence(i).generate_state(1)[0])
        out = {}
        for key, d in self.parameters.items():      # drawn in file order: stable per run
            if isinstance(d, Grid):
                out[key] = values[key]
            elif isinstance(d, Uniform):
                out[key] = float(rng.uniform(d.low, d.high))
            elif isinstance(d, Normal):
                out[key] = float(np.clip(rng.normal(d.mean, d.std), d.low, d.high))
            else:
                out[key] = d.values[int(rng.integers(len(d.values)))]
        return cell, out, seed

    def column_value(self, key: str, value):
        """What a result row holds for parameter ``key`` at ``value``: the grid's label,
        else the number, else the YAML text."""
        d = self.parameters[key]
        if isinstance(d, Grid) and d.labels is not None:
            return d.labels[d.values.index(value)]
        if isinstance(d, (Grid, Choice)) and not all(_is_number(v) for v in d.values):
            return _yaml_text(value)             # one type per column: all text
        return float(value) if _is_number(value) else str(value)

    def overrides(self, values: dict, seed: int) -> list[str]:
        """The ``--set`` items of one run."""
        items = list(self.fixed) + [f"{k}={_yaml_text(v)}" for k, v in values.items()]
        items += [f"{k}={seed}" for k in self.seed_keys]
        return items


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _yaml_text(v) -> str:
    if isinstance(v, str):
        return v                                     # YAML text, e.g. "!Pbvs {}"
    return yaml.safe_dump(v, default_flow_style=True).strip().removesuffix("...").strip()


# --- loading ----------------------------------------------------------------------------------

_KEYS = ("name", "description", "scenario", "set", "master_seed", "repeats", "parameters", "seed_keys",
         "metrics", "batch_size", "fast_path", "paired", "success")
#: the metrics a ``success:`` criterion may bound (numbers where smaller is better)
SUCCESS_METRICS = ("steps", "steps_to_threshold", "final_error_norm", "final_pixel_error_norm",
                   "final_true_pixel_error_norm", "final_position_error", "final_rotation_error_deg",
                   "max_retreat", "final_image_error_rms")


def load_campaign(path: str, repeats: int | None = None, only: tuple = ()) -> Campaign:
    """Read and check a campaign file; raises :class:`ScenarioError` naming the key.  Every
    key path is tried on the base scenario (the grid's ends, a draw of each distribution),
    so an unknown path or a value the scenario refuses stops the campaign before it runs.
    ``repeats``: replaces the file's ``repeats`` (a shorter or longer version of the same
    campaign; with ``paired: true`` its runs are the file's first starts); ``only``: grid
    labels (or values) whose cells alone run, each of which must name a cell."""
    try:
        with open(path, encoding="utf-8") as f:
            text = f.read()
    except (OSError, UnicodeDecodeError) as ex:
        raise ScenarioError(f"cannot read campaign '{path}': {ex}") from None
    c = parse_campaign(text, os.path.dirname(os.path.abspath(path)), source=path, repeats=repeats)
    if only:
        c = dataclasses.replace(c, only=tuple(only))
        known = {str(v) for j in range(c.n_cells) for v in c.cell_labels(j)}
        missing = [x for x in only if x not in known]
        if missing:
            raise ScenarioError(f"--only: {', '.join(map(echo, missing))} names no grid cell; the grid's labels: "
                                f"{cut(', '.join(sorted(known)))}")
    return c


def parse_campaign(text: str, base_dir: str, source: str = "<string>", try_values: bool = True,
                   scenario_text: str | None = None, repeats: int | None = None) -> Campaign:
    """Parse a campaign's text (paths relative to ``base_dir``); ``try_values``: load the
    scenario with each parameter's extremes (see :func:`load_campaign`);
    ``scenario_text``: the base scenario's text as read by the client (a worker does not
    read it from its own disk), else read from the file; ``repeats``: replaces the file's."""
    tree = read_tree(text, source)
    if not isinstance(tree, dict):
        raise ScenarioError(f"{source}: a campaign is a mapping of keys")
    for key in tree:
        if key not in _KEYS:
            raise ScenarioError(f"{source}: {key}: unknown key; a campaign accepts {', '.join(_KEYS)}")
    where = lambda key: f"{source}: {key}"  # noqa: E731
    name = tree.get("name") or os.path.splitext(os.path.basename(source))[0]
    if not isinstance(name, str):
        raise ScenarioError(f"{where('name')}: expected a string")
    scen = tree.get("scenario")
    if not isinstance(scen, str):
        raise ScenarioError(f"{where('scenario')}: required, the base scenario file (relative to the campaign)")
    scen_path = scen if os.path.isabs(scen) else os.path.join(base_dir, scen)
    scen_text = scenario_text
    if scen_text is None:
        try:
            with open(scen_path, encoding="utf-8") as f:
                scen_text = f.read()
        except (OSError, UnicodeDecodeError) as ex:
            raise ScenarioError(f"{where('scenario')}: cannot read '{scen_path}': {ex}") from None
    master_seed = _int(tree.get("master_seed", 0), where("master_seed"), 0, 2**63 - 1)
    file_repeats = _int(tree.get("repeats", 1), where("repeats"), 1, MAX_RUNS)
    if repeats is not None:
        repeats = _int(repeats, "--repeats", 1, MAX_RUNS)
    override, repeats = repeats, file_repeats if repeats is None else repeats
    paired = tree.get("paired", False)
    if not isinstance(paired, bool):
        raise ScenarioError(f"{where('paired')}: true or false, got {echo(paired)}")
    success = _success(tree.get("success"), where("success"))
    batch = tree.get("batch_size")
    batch = None if batch is None else _int(batch, where("batch_size"), 1, MAX_BATCH)
    fast = tree.get("fast_path", True)
    if not isinstance(fast, bool):
        raise ScenarioError(f"{where('fast_path')}: true or false, got {echo(fast)}")
    params = tree.get("parameters") or {}
    if not isinstance(params, dict):
        raise ScenarioError(f"{where('parameters')}: a mapping of scenario key paths to distributions")
    parameters = {}
    for key, node in params.items():
        k = f"parameters.{key}"
        if not isinstance(node, Tagged):
            raise ScenarioError(f"{where(k)}: a distribution: !Grid, !Uniform, !Normal or !Choice")
        parameters[key] = _distribution(node, where(k))
    fixed = tree.get("set") or []
    if not (isinstance(fixed, list) and all(isinstance(s, str) and "=" in s for s in fixed)):
        raise ScenarioError(f"{where('set')}: a list of KEY=VALUE items (as drake-vs run --set)")
    seed_keys = tree.get("seed_keys") or []
    if not (isinstance(seed_keys, list) and all(isinstance(s, str) for s in seed_keys)):
        raise ScenarioError(f"{where('seed_keys')}: a list of scenario key paths")
    explicit = tree.get("metrics") is not None
    metrics = tree.get("metrics") if explicit else list(METRICS)
    if not (isinstance(metrics, list) and metrics):
        raise ScenarioError(f"{where('metrics')}: a non-empty list, from {', '.join(METRICS)}")
    for m in metrics:
        if m not in METRICS:
            raise ScenarioError(f"{where('metrics')}: unknown metric {echo(m)}; one of {', '.join(METRICS)}")
    metrics = ["status"] + list(metrics) + [m for m, _ in success] + ["message"]   # every row says what happened
    fixed, parameters = _campaign_paths(scen_text, scen_path, base_dir, fixed, parameters)
    c = Campaign(name=name, scenario_path=os.path.abspath(scen_path), scenario_text=scen_text,
                 master_seed=master_seed, repeats=repeats, parameters=parameters,
                 seed_keys=tuple(seed_keys), metrics=tuple(dict.fromkeys(metrics)), fixed=fixed,
                 batch_size=batch, fast_path=fast, text=text, metrics_explicit=explicit, paired=paired,
                 success=success, repeats_override=override)
    if c.n_runs > MAX_RUNS:
        raise ScenarioError(f"{source}: {c.n_runs} runs; at most {MAX_RUNS}")
    if try_values:
        _try_on_scenario(c, source)
    return c


def _campaign_paths(scen_text: str, scen_path: str, base_dir: str, fixed: list, parameters: dict):
    """The ``set:`` items and the grid and choice values with the relative paths they give
    (a texture, a model) resolved from the campaign's folder ``base_dir``, then the working
    folder (:func:`drake_vs.app.scenario.loader.resolve_path`; the base scenario's own paths
    resolve from its folder when it is parsed).  Resolved here, the runs' ``--set`` items
    (and the worst runs' re-run commands) name the same files from any folder.  A grid whose
    value changes keeps its label (the text as written)."""
    try:
        tree = read_tree(scen_text, scen_path)
        if not isinstance(tree, dict):
            return tuple(fixed), parameters              # refused where the scenario is parsed
        tree = resolve_tree_paths(tree, source_folder(scen_path))
        items = []
        for item in fixed:
            items.append(resolve_override(item, tree, base_dir))
            tree = apply_override(tree, items[-1])
        out = {}
        for key, d in parameters.items():
            if isinstance(d, (Grid, Choice)):
                values = tuple(resolve_override(f"{key}={v}", tree, base_dir).split("=", 1)[1]
                               if isinstance(v, str) else v for v in d.values)
                if values != d.values:
                    d = Grid(values, d.labels or d.values) if isinstance(d, Grid) else Choice(values)
            out[key] = d
    except (ScenarioError, LookupError, TypeError):
        return tuple(fixed), parameters                  # a bad item: refused, naming it, by the checks
    return tuple(items), out


def _int(v, where: str, lo: int, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise ScenarioError(f"{where}: a whole number in [{lo}, {hi}], got {echo(v)}")
    return v


def _success(node, where: str) -> tuple:
    """``success:`` as ((metric, bound), ...): a mapping of :data:`SUCCESS_METRICS` to bounds."""
    if node is None:
        return ()
    if not isinstance(node, dict) or not node:
        raise ScenarioError(f"{where}: a mapping of metrics to upper bounds, e.g. "
                            "{final_position_error: 0.01, final_rotation_error_deg: 1.0}")
    out = []
    for m, bound in node.items():
        if m not in SUCCESS_METRICS:
            raise ScenarioError(f"{where}.{m if isinstance(m, str) else echo(m)}: not a metric a criterion can bound; one of "
                                f"{', '.join(SUCCESS_METRICS)}")
        b = _number(bound, f"{where}.{m}")
        if not b >= 0:
            raise ScenarioError(f"{where}.{m}: a bound >= 0, got {b:g}")
        out.append((m, b))
    return tuple(out)


def _number(v, where: str) -> float:
    if isinstance(v, str):
        try:
            v = float(v)
        except ValueError:
            pass
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ScenarioError(f"{where}: a finite number, got {echo(v)}")
    return float(v)


def _fields(node, where: str, allowed: tuple, required: tuple) -> dict:
    value = node.value if node.value != "" else {}
    if not isinstance(value, dict):
        raise ScenarioError(f"{where}: !{node.tag} takes a mapping {{{', '.join(allowed)}}}")
    for k in value:
        if k not in allowed:
            raise ScenarioError(f"{where}.{k}: unknown key; !{node.tag} accepts {', '.join(allowed)}")
    for k in required:
        if k not in value:
            raise ScenarioError(f"{where}.{k}: required by !{node.tag}")
    return value


def _values(v, where: str) -> tuple:
    if not isinstance(v, list) or not v:
        raise ScenarioError(f"{where}: a non-empty list (a grid with zero points cannot run)")
    if len(v) > MAX_GRID_POINTS:
        raise ScenarioError(f"{where}: at most {MAX_GRID_POINTS} values")
    out = []
    for x in v:
        if isinstance(x, float) and not math.isfinite(x):
            raise ScenarioError(f"{where}: values must be finite, got {x}")
        if not isinstance(x, (int, float, str, list)) or isinstance(x, bool):
            raise ScenarioError(f"{where}: numbers, lists or YAML text, got {echo(x)}")
        if isinstance(x, list) and _elements(x, MAX_VALUE_ELEMENTS) > MAX_VALUE_ELEMENTS:
            raise ScenarioError(f"{where}[{len(out)}]: a value of more than {MAX_VALUE_ELEMENTS} elements "
                                f"(nested YAML anchors?): {echo(x)}")
        if isinstance(x, str) and len(x) > 100 * ECHO_LIMIT:
            raise ScenarioError(f"{where}[{len(out)}]: a text of {len(x)} characters; at most {100 * ECHO_LIMIT}")
        out.append(x)
    return tuple(out)


def _distribution(node, where: str):
    if node.tag == "Grid":
        v = node.value if node.value != "" else {}
        if isinstance(v, dict) and "values" in v:
            _fields(node, where, ("values", "labels"), ("values",))
            values = _values(v["values"], f"{where}.values")
            labels = v.get("labels")
            if labels is not None:
                if not (isinstance(labels, list) and len(labels) == len(values)
                        and all(isinstance(x, str) and x for x in labels) and len(set(labels)) == len(labels)):
                    raise ScenarioError(f"{where}.labels: {len(values)} distinct non-empty strings, one per value")
                labels = tuple(labels)
            return Grid(values, labels)
        v = _fields(node, where, ("start", "stop", "num", "values"), ("start", "stop", "num"))
        start, stop = _number(v["start"], f"{where}.start"), _number(v["stop"], f"{where}.stop")
        num = v["num"]
        if isinstance(num, bool) or not isinstance(num, int) or not 1 <= num <= MAX_GRID_POINTS:
            raise ScenarioError(f"{where}.num: a whole number of points in [1, {MAX_GRID_POINTS}] "
                                f"(a grid with zero points cannot run), got {echo(num)}")
        return Grid(tuple(float(x) for x in np.linspace(start, stop, num)))
    if node.tag == "Uniform":
        v = _fields(node, where, ("low", "high"), ("low", "high"))
        lo, hi = _number(v["low"], f"{where}.low"), _number(v["high"], f"{where}.high")
        if not lo < hi:
            raise ScenarioError(f"{where}: low must be below high, got [{lo:g}, {hi:g}]")
        return Uniform(lo, hi)
    if node.tag == "Normal":
        v = _fields(node, where, ("mean", "std", "low", "high"), ("mean", "std"))
        mean, std = _number(v["mean"], f"{where}.mean"), _number(v["std"], f"{where}.std")
        if not std > 0:
            raise ScenarioError(f"{where}.std: must be positive, got {std:g}")
        lo = _number(v["low"], f"{where}.low") if "low" in v else -math.inf
        hi = _number(v["high"], f"{where}.high") if "high" in v else math.inf
        if not lo < hi:
            raise ScenarioError(f"{where}: low must be below high, got [{lo:g}, {hi:g}]")
        return Normal(mean, std, lo, hi)
    if node.tag == "Choice":
        v = _fields(node, where, ("values",), ("values",))
        return Choice(_values(v["values"], f"{where}.values"))
    raise ScenarioError(f"{where}: unknown distribution !{node.tag}; one of !Grid, !Uniform, !Normal, !Choice")


def _refusal(c: Campaign, overrides: list[str]) -> ScenarioError | None:
    """The scenario's refusal of ``overrides`` (None: accepted; an unseen start is one run's
    outcome, not a refusal)."""
    try:
        parse_scenario(c.scenario_text, source=c.scenario_path, overrides=overrides, check_start=False)
    except ScenarioError as ex:
        return ex
    return None


def _try_on_scenario(c: Campaign, source: str) -> None:
    """Load the base scenario with the ``set:`` items (one at a time: a refusal names the
    item), with each ``seed_keys`` item at run 0's seed, then with each parameter at its
    extremes (grid ends, distribution bounds or a draw, each choice), one parameter at a
    time over the first run's values, so that a bad key path or value is refused with its
    key before any work starts (a start where the target is out of view is not refused:
    that is one run's outcome, ``bad_parameters``)."""
    _, first, seed = c.run_parameters(0)
    refuses = lambda what, ex: ScenarioError(f"{source}: {what}: the scenario refuses it: {cut(str(ex), 1000)}")  # noqa: E731
    if _refusal(c, list(c.fixed)) is not None:
        for j, item in enumerate(c.fixed):
            if (ex := _refusal(c, list(c.fixed[:j + 1]))) is not None:
                raise refuses(f"set: {cut(item)}", ex)
    for k in c.seed_keys:
        if (ex := _refusal(c, [*c.fixed, f"{k}={seed}"])) is not None:
            raise refuses(f"seed_keys: {cut(k)} (set to each run's seed, e.g. {seed})", ex)
    for key, d in c.parameters.items():
        if isinstance(d, (Grid, Choice)):
            if all(_is_number(v) for v in d.values):      # a numeric grid: its ends
                probes = list(dict.fromkeys(_yaml_text(v) for v in (min(d.values), max(d.values))))
            else:                                          # text values: each distinct one
                probes = list(dict.fromkeys(_yaml_text(v) for v in d.values))
        elif isinstance(d, Uniform):
            probes = [_yaml_text(d.low), _yaml_text(d.high)]
        else:            # the mean (clipped to the bounds) and the finite bounds: a draw can
            # land anywhere, and one the scenario refuses is that run's bad_parameters row
            probes = list(dict.fromkeys(_yaml_text(float(x)) for x in
                                        (np.clip(d.mean, d.low, d.high), d.low, d.high) if math.isfinite(x)))
        for text in probes:
            overrides = list(c.fixed) + [f"{k}={_yaml_text(v)}" for k, v in first.items() if k != key]
            overrides.append(f"{key}={text}")
            overrides += [f"{k}={seed}" for k in c.seed_keys]
            if (ex := _refusal(c, overrides)) is not None:
                raise refuses(f"parameters.{cut(key)} = {cut(text)}", ex)
    if (ex := _refusal(c, c.overrides(first, seed))) is not None:     # run 0 as it will run
        raise refuses("run 0 (set, parameters, seed_keys)", ex)


__all__ = ["Campaign", "Grid", "Uniform", "Normal", "Choice", "load_campaign", "parse_campaign", "METRICS",
           "SUCCESS_METRICS", "cut", "echo"]
