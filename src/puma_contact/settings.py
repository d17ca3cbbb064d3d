"""Experiment settings: loaded from experiments/*.toml, overridden, validated in one place.

Resolution order: defaults.toml, then scenarioN.toml, then the ARHFPC preset
(presets/NAME.toml, chosen by the `preset` setting), then the experiment file of
`--config NAME|PATH` (the `config` setting), then `--set key=value` overrides
(dotted keys for nested tables). defaults.toml, the controller kinds' gains declared with a
default (interfaces.KIND_TABLE) and presets/paper.toml are the schema: a key they do not
have is unknown, and a value must have the type of its default (an integer is
accepted where a float is expected). Every preset defines the same keys as the paper's.
"""

from __future__ import annotations

import copy
import difflib
import json
import math
import re
import tomllib
from dataclasses import dataclass, make_dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar, get_origin, get_type_hints

from puma_contact.interfaces import (
    KIND_TABLE,
    TUNE_RANGE,
    AntiWindup,
    ControllerKind,
    Hybrid,
    Nominal,
    Observer,
    Saturation,
    names,
)
from puma_contact.robot.resources import experiments_dir

Settings = dict[str, Any]

CHOICES: dict[str, tuple] = {
    "scenario": (1, 2, 3),
    "controller": names(ControllerKind),  # the built-in ones; plugins are looked up when named
    "task": ("plate_sweep", "paper_joint"),
    "hybrid": names(Hybrid),
    "nominal": names(Nominal),
    "wall.model": ("plate", "spring"),
    "wall.side": ("above", "below"),
    "saturation": names(Saturation),
    "force_pi.anti_windup": names(AntiWindup),
    "arhfpc.rbf_inputs": ("raw", "normalised"),
    "arhfpc.observer": names(Observer),
}
# Where a resolved value came from, in the order the layers apply.
SOURCES = ("default", "scenario", "preset", "config", "--set")


def _kind_keys(sign: str) -> tuple[str, ...]:
    """The kinds' gains whose values must have this sign (interfaces.KIND_TABLE)."""
    return tuple(f"{k.name}.{g.key}" for k in KIND_TABLE for g in k.gains if g.sign == sign)


# Values that must be > 0, or >= 0; a key ending in ".*" covers a whole table.
POSITIVE = (
    "duration",
    "dt",
    "control_period",
    "torque_limit",
    "wall.k_e",
    "recording.block_ticks",
    "metrics.settle_band",
    "k_e_nominal",
    *_kind_keys("> 0"),
)
NON_NEGATIVE = (
    "d_scale",
    "tau_d_scale",
    "tau_d_amplitude",
    "lambda_d",
    "disturbance_seed",
    "wall.friction",
    "wall.damping_ratio",
    "friction.*",
    "force_pi.*",
    "metrics.transient",
    "metrics.settle_hold",
    "metrics.contact_grace",
    "faults.*",
    *_kind_keys(">= 0"),
)
# The kinds' gains with a default (the rest come from the preset), as TOML values.
KIND_DEFAULTS: Settings = {
    k.name: {g.key: list(g.default) if isinstance(g.default, tuple) else g.default for g in k.gains}
    for k in KIND_TABLE
    if all(g.default is not None for g in k.gains)
}
FROM_PRESET = tuple(f"{k.name}.{g.key}" for k in KIND_TABLE for g in k.gains if g.default is None)
REFERENCE_PRESET = "paper"
SEARCH_SPACE = "search_space.toml"  # experiments/: the gains `tune` varies (not a run setting)
MAX_DT = 0.001  # s: EXPERIMENT.md section 4
MIN_DT = 1e-6  # s: a smaller physics step would take hours per simulated second
MAX_TASK_AMPLITUDE = 1e3


class SettingsError(ValueError):
    """A setting the user gave is not allowed; the message is one line naming it."""


def _load_toml(path: Path) -> Settings:
    try:
        with path.open("rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise SettingsError(f"settings file {path} does not exist") from None
    except tomllib.TOMLDecodeError as exc:
        raise SettingsError(f"settings file {path} is not valid TOML: {exc}") from None
    except UnicodeDecodeError as exc:
        raise SettingsError(f"settings file {path} is not UTF-8 text (byte {exc.start}), so not TOML") from None
    except RecursionError:
        raise SettingsError(f"settings file {path} nests arrays or tables too deeply") from None


def flatten(tree: Settings, prefix: str = "") -> dict[str, Any]:
    """{'wall': {'k_e': 100}} -> {'wall.k_e': 100}."""
    flat: dict[str, Any] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            flat.update(flatten(value, name + "."))
        else:
            flat[name] = value
    return flat


def unflatten(flat: dict[str, Any]) -> Settings:
    """{'wall.k_e': 100} -> {'wall': {'k_e': 100}}, the inverse of flatten."""
    tree: Settings = {}
    for key, value in flat.items():
        node = tree
        *parents, leaf = key.split(".")
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    return tree


def _type_name(value: Any) -> str:
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int):
        return "an integer"
    if isinstance(value, float):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list):
        return f"a list of {len(value)} numbers"
    return type(value).__name__


def _coerce(key: str, value: Any, default: Any) -> Any:
    """Return value with the default's type, or raise SettingsError."""
    if isinstance(default, bool) or isinstance(value, bool):
        if isinstance(default, bool) and isinstance(value, bool):
            return value
    elif isinstance(default, float) and isinstance(value, (int, float)):
        return _as_float(key, value)
    elif isinstance(default, int) and isinstance(value, int):
        return value
    elif isinstance(default, str) and isinstance(value, str):
        return value
    elif isinstance(default, list) and isinstance(value, list) and len(value) == len(default):
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            return [_as_float(key, v) for v in value]
    raise SettingsError(f"setting {key}={value!r}: expected {_type_name(default)}")


def _as_float(key: str, value: int | float) -> float:
    try:
        return float(value)
    except OverflowError:
        raise SettingsError(f"setting {key}={str(value)[:12]}...: too large for a number") from None


def _unknown(key: str, known: list[str]) -> SettingsError:
    close = difflib.get_close_matches(key, known, n=1)
    hint = f" (did you mean {close[0]}?)" if close else ""
    return SettingsError(f"unknown setting {key!r}{hint}")


def merge(base: Settings, overrides: dict[str, Any], schema: dict[str, Any]) -> Settings:
    """Apply flat dotted overrides to a settings tree, checking names and types."""
    result = copy.deepcopy(base)
    for key, value in overrides.items():
        if key not in schema:
            raise _unknown(key, list(schema))
        node = result
        *parents, leaf = key.split(".")
        for part in parents:
            node = node[part]
        node[leaf] = _coerce(key, value, schema[key])
    return result


# A number on the command line as people write it: TOML's 0x10, 0o7 and 1_0 are typos there.
_DECIMAL = re.compile(r"[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?|[+-]?(inf|nan)")


def parse_override(text: str) -> tuple[str, Any]:
    """'wall.k_e=200' -> ('wall.k_e', 200); the value is read as TOML, else as a string."""
    key, sep, raw = text.partition("=")
    key, raw = key.strip(), raw.strip()
    if not sep or not key:
        raise SettingsError(f"--set {text!r}: expected key=value")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        return key, raw
    if isinstance(value, int | float) and not isinstance(value, bool) and not _DECIMAL.fullmatch(raw):
        raise SettingsError(f"--set {text!r}: write the number in plain decimal (like 16, -0.5 or 1e3)")
    return key, value


def _matches(key: str, patterns: tuple[str, ...]) -> bool:
    return any(key == p or (p.endswith(".*") and key.startswith(p[:-1])) for p in patterns)


def _check_number(key: str, value: Any) -> None:
    values = value if isinstance(value, list) else [value]
    if isinstance(value, (int, float, list)) and not isinstance(value, bool):
        if not all(math.isfinite(_as_float(key, v)) for v in values):
            raise SettingsError(f"setting {key}={value!r}: must be finite")
        if _matches(key, POSITIVE) and not all(v > 0 for v in values):
            raise SettingsError(f"setting {key}={value!r}: must be > 0")
        if _matches(key, NON_NEGATIVE) and not all(v >= 0 for v in values):
            raise SettingsError(f"setting {key}={value!r}: must be >= 0")


def validate(settings: Settings) -> Settings:
    """Check choices, signs and the timing rules; return the settings unchanged."""
    flat = flatten(settings)
    for key, allowed in CHOICES.items():
        if key == "controller" and isinstance(flat[key], str) and flat[key] not in allowed:
            from puma_contact.plugins import controller_names  # plugins are looked up only when named

            allowed = controller_names()
        if not _is_one_of(flat[key], allowed):
            options = ", ".join(str(a) for a in allowed)
            raise SettingsError(f"setting {key}={flat[key]!r}: allowed values are {options}")
    for key, value in flat.items():
        _check_number(key, value)
    low, high = flat["arhfpc.rbf_range"]
    if not low < high:
        raise SettingsError(f"setting arhfpc.rbf_range={[low, high]!r}: needs low < high")
    dt, period = flat["dt"], flat["control_period"]
    if not MIN_DT <= dt <= MAX_DT:
        raise SettingsError(f"setting dt={dt!r}: the physics step must be between {MIN_DT} and {MAX_DT} s")
    if period > 1.0:
        raise SettingsError(f"setting control_period={period!r}: must be <= 1 s")
    ratio = period / dt
    if abs(ratio - round(ratio)) > 1e-9 * ratio:
        raise SettingsError(f"setting dt={dt!r}: must divide control_period={period!r} into whole steps")
    if not 60.0 <= flat["recording.view_rate"] <= 1.0 / period:
        raise SettingsError(
            f"setting recording.view_rate={flat['recording.view_rate']!r}: allowed 60 to {1.0 / period:g} Hz"
        )
    if flat["duration"] < period:
        raise SettingsError(f"setting duration={flat['duration']!r}: must be >= control_period")
    return settings


def presets(folder: Path | None = None) -> list[str]:
    """Names of the ARHFPC presets in experiments/presets/."""
    return sorted(p.stem for p in ((folder or experiments_dir()) / "presets").glob("*.toml"))


def _is_one_of(value: Any, allowed: tuple | list) -> bool:
    """Membership without Python's 1 == 1.0 == True."""
    return any(type(value) is type(a) and value == a for a in allowed)


def _choose(key: str, overrides: dict[str, Any], default: Any, allowed: tuple | list) -> Any:
    chosen = overrides.get(key, default)
    if not _is_one_of(chosen, allowed):
        options = ", ".join(str(a) for a in allowed)
        raise SettingsError(f"setting {key}={chosen!r}: allowed values are {options}")
    return chosen


def config_path(name: str, folder: Path | None = None) -> Path:
    """The file of `--config NAME|PATH`: a file of the user's own if it exists, else
    experiments/NAME.toml (NAME with or without .toml)."""
    folder = folder or experiments_dir()
    path = Path(name).expanduser()
    if path.is_file():
        return path.resolve()
    if path.exists():  # a folder, FIFO or device would hang or fail in the reading
        raise SettingsError(f"config {name!r}: is {_file_kind(path)}, not a TOML file")
    if "/" not in name and "\\" not in name:
        packaged = folder / (name if name.endswith(".toml") else f"{name}.toml")
        if packaged.is_file():
            return packaged
    shipped = ", ".join(configs(folder))
    raise SettingsError(
        f"config {name!r}: no such file, and no experiments/{Path(name).stem}.toml (shipped: {shipped})"
    )


def _file_kind(path: Path) -> str:
    if path.is_dir():
        return "a folder"
    if path.is_fifo():
        return "a FIFO"
    if path.is_char_device() or path.is_block_device():
        return "a device"
    return "not a regular file"


def configs(folder: Path | None = None) -> list[str]:
    """Names of the experiment files shipped in experiments/ (not defaults or scenarios)."""
    files = (folder or experiments_dir()).glob("*.toml")
    not_configs = ("defaults", Path(SEARCH_SPACE).stem)
    return sorted(p.stem for p in files if p.stem not in not_configs and not p.stem.startswith("scenario"))


def _config_label(path: Path, folder: Path) -> str:
    """A shipped file by its name, a user's file by its absolute path (so workers find it)."""
    return path.stem if path.parent == folder else str(path)


def _load_config(name: str, folder: Path, schema: dict[str, Any]) -> tuple[Path, dict[str, Any]]:
    path = config_path(name, folder)
    try:
        values = flatten(_load_toml(path))
        if "config" in values:
            raise SettingsError("setting config: an experiment file cannot name another one")
        for key, allowed in (("scenario", CHOICES["scenario"]), ("preset", presets(folder))):
            if key in values:
                _choose(key, values, None, allowed)
        for key, value in values.items():
            if key not in schema:
                raise _unknown(key, list(schema))
            values[key] = _coerce(key, value, schema[key])
    except SettingsError as exc:
        raise SettingsError(f"config {path}: {exc}") from None
    except RecursionError:  # tables nested too deeply for flatten
        raise SettingsError(f"config {path}: nests arrays or tables too deeply") from None
    return path, values


def resolve(
    scenario: int | None = None,
    overrides: dict[str, Any] | None = None,
    folder: Path | None = None,
    config: str | None = None,
) -> Settings:
    """Build the validated settings of one run from the TOML files and the overrides.

    `config` (or the override `config`) names an experiment file, see `config_path`."""
    return resolve_sources(scenario, overrides, folder, config)[0]


def resolve_sources(
    scenario: int | None = None,
    overrides: dict[str, Any] | None = None,
    folder: Path | None = None,
    config: str | None = None,
) -> tuple[Settings, dict[str, str]]:
    """`resolve`, plus the source of every value (flat key -> one of SOURCES)."""
    folder = folder or experiments_dir()
    defaults = _load_toml(folder / "defaults.toml") | copy.deepcopy(KIND_DEFAULTS)
    defaults.update(_load_toml(folder / "presets" / f"{REFERENCE_PRESET}.toml"))
    schema = flatten(defaults)
    sources = dict.fromkeys(schema, "default")
    overrides = dict(overrides or {})
    if scenario is not None:
        overrides["scenario"] = scenario
    if config is not None:
        overrides["config"] = config
    config_values: dict[str, Any] = {}
    if overrides.get("config"):
        if not isinstance(overrides["config"], str):
            raise SettingsError(f"setting config={overrides['config']!r}: expected a file name or path")
        path, config_values = _load_config(overrides["config"], folder, schema)
        overrides["config"] = _config_label(path, folder)
    # The config may choose the scenario and the preset; the command line still wins.
    chosen = _choose("scenario", overrides, config_values.get("scenario", defaults["scenario"]), CHOICES["scenario"])
    scenario_values = flatten(_load_toml(folder / f"scenario{chosen}.toml"))
    settings = merge(defaults, scenario_values, schema)
    preset = _choose("preset", overrides, config_values.get("preset", settings["preset"]), presets(folder))
    preset_values = flatten(_load_toml(folder / "presets" / f"{preset}.toml"))
    missing = sorted(set(FROM_PRESET) - set(preset_values))
    if missing:
        raise SettingsError(f"preset {preset!r} does not set {', '.join(missing)}")
    settings = merge(settings, preset_values, schema)
    if config_values:
        settings = merge(settings, config_values, schema)
        try:
            validate(settings)
        except SettingsError as exc:
            raise SettingsError(f"config {path}: {exc}") from None
    settings = merge(settings, overrides, schema)
    for label, layer in zip(SOURCES[1:], (scenario_values, preset_values, config_values, overrides), strict=False):
        sources.update(dict.fromkeys(layer, label))
    if overrides.get("config"):
        sources["config"] = "config"
    return validate(settings), sources


def toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string has JSON's escapes
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    return repr(value)


def to_toml(settings: Settings, sources: dict[str, str] | None = None) -> str:
    """The settings as TOML, each value commented with its source when sources are given.

    `config` is written as a comment: an experiment file cannot name another one, and so the
    text can be saved and passed back with --config. With sources, a kind's table has its
    note (interfaces.KIND_TABLE) as a comment line above it."""
    flat = flatten(settings)

    def line(key: str, leaf: str) -> str:
        text = f"{'# ' if key == 'config' else ''}{leaf} = {toml_value(flat[key])}"
        return f"{text:35s} # {sources[key]}" if sources else text

    top = [line(k, k) for k in flat if "." not in k]
    tables: dict[str, list[str]] = {}
    for key in flat:
        if "." in key:
            table, leaf = key.rsplit(".", 1)
            tables.setdefault(table, []).append(line(key, leaf))
    notes = {k.name: f"# [{k.name}]: {k.note}\n" for k in KIND_TABLE} if sources else {}
    parts = ["\n".join(top)] + [f"{notes.get(t, '')}[{t}]\n" + "\n".join(lines) for t, lines in tables.items()]
    return "\n\n".join(parts) + "\n"


# ----------------------------------------------------------------------- tune's search space


@dataclass(frozen=True)
class GainRange:
    """One gain `tune` varies: the setting `key`, drawn log-uniform as a factor from `low` to
    `high` of its resolved value (fixed at `low` when low == high)."""

    key: str
    low: float
    high: float

    @property
    def fixed(self) -> bool:
        return self.low == self.high


def _gain_key(controller: str, name: str) -> str:
    """tune.pd.kp -> pd.kp, tune.pd.force_pi.kp0 -> force_pi.kp0."""
    rest = name.removeprefix(f"tune.{controller}.")
    return rest if "." in rest else f"{controller}.{rest}"


def search_space(settings: Settings, overrides: dict[str, Any], folder: Path | None = None) -> list[GainRange]:
    """The gains `tune` varies for the settings' controller: those its kind declares
    (interfaces.KIND_TABLE, each by TUNE_RANGE), then its table of
    experiments/search_space.toml, then the `tune.CONTROLLER.GAIN=[low, high]` overrides."""
    controller = settings["controller"]
    declared = {
        key: list(TUNE_RANGE)
        for k in KIND_TABLE
        if k.name == controller
        for key in [g.key for g in k.gains if g.tune] + list(k.tune_also)
    }
    table = declared | flatten(_load_toml((folder or experiments_dir()) / SEARCH_SPACE).get(controller, {}))
    if not table:
        raise SettingsError(f"controller {controller!r}: {SEARCH_SPACE} has no search space for it")
    schema = {f"tune.{controller}.{k}": v for k, v in table.items()}
    ranges = dict(schema)
    for key, value in overrides.items():
        if key not in schema:
            raise _unknown(key, list(schema))
        ranges[key] = _coerce(key, value, schema[key])
    flat = flatten(settings)
    space = []
    for name, (low, high) in ranges.items():
        if not (math.isfinite(low) and math.isfinite(high) and low > 0):
            raise SettingsError(f"setting {name}={[low, high]!r}: a log-uniform range needs finite bounds > 0")
        if low > high:
            raise SettingsError(f"setting {name}={[low, high]!r}: needs low <= high (low == high fixes the gain)")
        key = _gain_key(controller, name)
        values = flat[key] if isinstance(flat[key], list) else [flat[key]]
        if not all(v > 0 for v in values):
            raise SettingsError(f"setting {key}={flat[key]!r}: tune scales it log-uniform, so it must be > 0")
        space.append(GainRange(key, low, high))
    return space


def scaled(value: Any, factor: float) -> Any:
    """A gain (a number or a per-joint list) times a factor."""
    return [v * factor for v in value] if isinstance(value, list) else value * factor


# ----------------------------------------------------------------------- typed sections
# Each part takes only what it reads, so its signature shows what it depends on. They are
# built here from validated settings.


@dataclass(frozen=True)
class MetricsSettings:
    """What the metrics read (docs/experiment.md, section Metrics)."""

    transient: float  # s before the force metrics count
    settle_band: float  # N
    settle_hold: float  # s
    contact_grace: float  # s before a contact loss counts
    control_period: float  # s
    torque_limit: tuple[float, ...]  # N m per joint
    plate_mass: float  # kg of the wall's plate (0 for the spring environment, which has none)
    two_sided: bool  # the wall pulls on its free side: no contact to lose, time in tension instead


@dataclass(frozen=True)
class FaultSettings:
    """What the fault checks read: the [faults] table, the grace time and the period."""

    joint_limit_margin: float  # rad beyond a joint's range
    plate_stop_margin: float  # m before the plate's far stop
    max_contact_loss: float  # s without force that is a fault (0: off)
    contact_grace: float  # s
    control_period: float  # s


@dataclass(frozen=True)
class WallSettings:
    """The environment: the [wall] table (docs/experiment.md, Environment models)."""

    x_e: float  # m: rest height of the face
    k_e: float  # N/m
    friction: float  # probe-wall friction coefficient
    damping_ratio: float
    model: str  # plate | spring
    one_sided: bool  # spring only: never pulls
    side: str  # above | below

    @property
    def into(self) -> float:
        """+1 when the wall is above the robot (pressed upward), -1 for a table below."""
        return 1.0 if self.side == "above" else -1.0

    @classmethod
    def of(cls, wall: dict[str, Any]) -> WallSettings:
        """From a [wall] table; a recording made before a key existed gets its default."""
        return cls(
            float(wall["x_e"]),
            float(wall["k_e"]),
            float(wall.get("friction", 0.0)),
            float(wall.get("damping_ratio", 0.0)),
            str(wall.get("model", "plate")),
            bool(wall.get("one_sided", False)),
            str(wall.get("side", "above")),
        )


@dataclass(frozen=True)
class PlantSettings:
    """What the plant reads: the physics step, the wall, the robot's options, the torque
    limits, joint friction (2) and the disturbances (65)-(67)."""

    dt: float  # s
    wall: WallSettings
    motor_inertia: bool
    joint_limits: bool
    torque_limit: tuple[float, ...]  # N m per joint
    friction: tuple[float, ...]  # phi1, gamma1, phi2, gamma2, phi3, gamma3
    tau_d_amplitude: float  # N m, times tau_d_scale
    d_scale: float
    disturbance_seed: int


# The gain tables, one section each: a field per key of the table (tests check both).


@dataclass(frozen=True)
class ForcePISettings:
    """[force_pi]: the baselines' fixed-gain PI force loop (41), every controller's anti-windup."""

    kp0: float
    ki0: float
    anti_windup: str  # none | clamp | conditional (D21)
    integral_limit: float  # N s, for clamp


def _section_class(kind: Any) -> type:
    """A kind's typed section, a frozen dataclass with a field per gain (interfaces.KIND_TABLE)."""
    doc = f"[{kind.name}]: {kind.note}."
    fields = [(g.key, g.hint) for g in kind.gains]
    cls = make_dataclass(f"{kind.name.title()}Settings", fields, frozen=True, namespace={"__doc__": doc})
    cls.__module__ = __name__
    return cls


SECTIONS: dict[str, type] = {k.name: _section_class(k) for k in KIND_TABLE}  # by kind name


@dataclass(frozen=True)
class SharedControlSettings:
    """What every built-in controller reads: its period, the hybrid mode, the task's kind and
    direction, its nominal model's uncertainty (7) and the PI force loop [force_pi]."""

    control_period: float  # s
    hybrid: str  # projected | literal
    cartesian: bool  # the task is a TCP path (plate_sweep), not a joint path
    into: float  # +1 wall above, -1 below
    dM: float
    dC: float
    dG: float
    motor_inertia: bool
    nominal: str  # rne | closed_form
    force_pi: ForcePISettings


if TYPE_CHECKING:

    class ControlSettings(SharedControlSettings):
        """As the type checker sees it: the kinds' sections are fields made from the table at
        run time, so each is typed Any."""

        def __getattr__(self, name: str) -> Any: ...

else:
    ControlSettings = make_dataclass(
        "ControlSettings",
        list(SECTIONS.items()),
        bases=(SharedControlSettings,),
        frozen=True,
        namespace={
            "__doc__": "SharedControlSettings and one typed section per controller kind, by its name.",
            "__module__": __name__,
        },
    )


GAIN_TABLES = ("force_pi", *names(ControllerKind))  # the tables ControlSettings types, by name


@dataclass(frozen=True)
class RecordingSettings:
    """What a recorder or viewer reads, and the run's flat resolved settings, which it stores
    as the recording's metadata (a record of the run, not read)."""

    controller: str
    control_period: float  # s
    block_ticks: int
    view_rate: float  # Hz
    torque_limit: tuple[float, ...]  # N m per joint
    wall: WallSettings
    metadata: dict[str, Any]  # the flat resolved settings

    @property
    def view_every(self) -> int:
        """Ticks between two samples of the 3D views (at view_rate)."""
        return max(1, round(1.0 / (self.view_rate * self.control_period)))


S = TypeVar("S")


def section(cls: type[S], table: dict[str, Any]) -> S:
    """A table of validated settings as its typed section: each field from the key of its
    name, with the field's type (a list becomes a tuple of floats)."""
    hints = get_type_hints(cls)
    if set(table) != set(hints):
        raise ValueError(f"{cls.__name__} has fields {sorted(hints)}, the table keys {sorted(table)}")
    return cls(**{key: _as_field(table[key], hint) for key, hint in hints.items()})


def _as_field(value: Any, hint: Any) -> Any:
    if get_origin(hint) is tuple:
        return tuple(float(v) for v in value)
    return hint(value)


def metrics_settings(settings: Settings) -> MetricsSettings:
    from puma_contact.robot.model import plate_mass  # MuJoCo, only where metrics are made

    m, wall = settings["metrics"], settings["wall"]
    spring = wall["model"] == "spring"
    return MetricsSettings(
        float(m["transient"]),
        float(m["settle_band"]),
        float(m["settle_hold"]),
        float(m["contact_grace"]),
        float(settings["control_period"]),
        tuple(float(x) for x in settings["torque_limit"]),
        0.0 if spring else plate_mass(),
        spring and not wall["one_sided"],
    )


def fault_settings(settings: Settings) -> FaultSettings:
    f = settings["faults"]
    return FaultSettings(
        float(f["joint_limit_margin"]),
        float(f["plate_stop_margin"]),
        float(f["max_contact_loss"]),
        float(settings["metrics"]["contact_grace"]),
        float(settings["control_period"]),
    )


def plant_settings(settings: Settings) -> PlantSettings:
    f = settings["friction"]
    return PlantSettings(
        float(settings["dt"]),
        WallSettings.of(settings["wall"]),
        bool(settings["robot"]["motor_inertia"]),
        bool(settings["robot"]["joint_limits"]),
        tuple(float(x) for x in settings["torque_limit"]),
        tuple(float(f[k]) for k in ("phi1", "gamma1", "phi2", "gamma2", "phi3", "gamma3")),
        float(settings["tau_d_amplitude"] * settings["tau_d_scale"]),
        float(settings["d_scale"]),
        int(settings["disturbance_seed"]),
    )


def control_settings(settings: Settings) -> ControlSettings:
    u = settings["uncertainty"]
    hints = get_type_hints(ControlSettings)
    return ControlSettings(
        float(settings["control_period"]),
        str(settings["hybrid"]),
        settings["task"] == "plate_sweep",
        WallSettings.of(settings["wall"]).into,
        float(u["dM"]),
        float(u["dC"]),
        float(u["dG"]),
        bool(settings["robot"]["motor_inertia"]),
        str(settings["nominal"]),
        **{table: section(hints[table], settings[table]) for table in GAIN_TABLES},
    )


def recording_settings(settings: Settings) -> RecordingSettings:
    r = settings["recording"]
    return RecordingSettings(
        str(settings["controller"]),
        float(settings["control_period"]),
        int(r["block_ticks"]),
        float(r["view_rate"]),
        tuple(float(x) for x in settings["torque_limit"]),
        WallSettings.of(settings["wall"]),
        flatten(settings),
    )


@dataclass(frozen=True)
class Sections:
    """Every part's section of one run's settings, built once (`sections`) and handed down."""

    plant: PlantSettings
    control: ControlSettings
    faults: FaultSettings
    metrics: MetricsSettings
    recording: RecordingSettings


def sections(settings: Settings) -> Sections:
    """The sections of validated settings (`Experiment` builds them once per run)."""
    return Sections(
        plant_settings(settings),
        control_settings(settings),
        fault_settings(settings),
        metrics_settings(settings),
        recording_settings(settings),
    )
