"""Command lines generated from config dataclasses (``tyro``): each field is a flag
(``train_n`` -> ``--train-n``), its docstring the help, its default the default; ``--config
FILE`` (a saved ``.json`` or ``.yaml`` run config) replaces the defaults, and flags given
after it override single fields. A command adds its own non-config flags (``--out`` ...) as
a small dataclass of its own.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path
from typing import Annotated, Any, Callable, TypeVar

T = TypeVar("T")


class ConfigFileError(ValueError):
    """A ``--config`` file that is missing, unreadable or does not fit the config."""


def read_config_file(path: str | Path) -> dict:
    """A saved run config as a dict (JSON, or YAML by suffix)."""
    path = Path(path)
    if not path.is_file():
        raise ConfigFileError(f"--config {str(path)!r} does not exist")
    try:
        text = path.read_text()
        if path.suffix.lower() in (".yaml", ".yml"):
            import yaml

            data = yaml.safe_load(text)
        else:
            data = json.loads(text)
    except (OSError, ValueError) as exc:  # json.JSONDecodeError and yaml.YAMLError are ValueErrors or wrap them
        raise ConfigFileError(f"--config {str(path)!r} is not readable as {path.suffix or 'JSON'}: {exc}") from exc
    except Exception as exc:  # yaml.YAMLError is not a ValueError
        raise ConfigFileError(f"--config {str(path)!r} is not readable: {exc}") from exc
    if not isinstance(data, dict):
        raise ConfigFileError(f"--config {str(path)!r} holds a {type(data).__name__}, expected a mapping of fields")
    return data


def nested_diff(a: dict, b: dict, prefix: str = "") -> list[str]:
    """Dotted names of the fields where two (nested) config dicts differ."""
    out: list[str] = []
    for k in sorted(set(a) | set(b)):
        va, vb = a.get(k), b.get(k)
        if isinstance(va, dict) and isinstance(vb, dict):
            out += nested_diff(va, vb, f"{prefix}{k}.")
        elif va != vb:
            out.append(f"{prefix}{k}")
    return out


def config_from_dict(cls: type[T], data: dict) -> T:
    """``cls(**data)`` for a (possibly nested) frozen dataclass: nested dataclass fields from
    dicts, lists to tuples where the field is a tuple; unknown keys are an error naming them."""
    hints = _resolved_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ConfigFileError(f"{cls.__name__} has no field(s) {', '.join(unknown)}; known: {', '.join(sorted(names))}")
    kwargs = {key: _convert(hints.get(key), value) for key, value in data.items()}
    return cls(**kwargs)


def _convert(kind, value):
    """A JSON value back into the type a field declares: dataclasses (also inside Optional,
    tuples and tuples of dataclasses) from dicts, tuples from lists."""
    import typing

    if kind is None:
        return _tuplify(value)
    origin, args = typing.get_origin(kind), typing.get_args(kind)
    if origin in (typing.Union, getattr(__import__("types"), "UnionType", None)):
        members = [a for a in args if a is not type(None)]
        if value is None:
            return None
        for member in members:  # the first member the value's shape fits
            if isinstance(value, dict) and dataclasses.is_dataclass(member):
                return config_from_dict(member, value)
            if isinstance(value, list) and (member is tuple or typing.get_origin(member) is tuple):
                return _convert(member, value)
        return _tuplify(value)
    if isinstance(value, dict) and dataclasses.is_dataclass(kind):
        return config_from_dict(kind, value)
    if isinstance(value, list) and (kind is tuple or origin is tuple):
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(args[0], v) for v in value)
        if args and len(args) == len(value):
            return tuple(_convert(a, v) for a, v in zip(args, value))
        return _tuplify(value)
    return _tuplify(value) if isinstance(value, list) else value


def _tuplify(value):
    """JSON lists back to the tuples they were (nested ones too)."""
    return tuple(_tuplify(v) for v in value) if isinstance(value, list) else value


def _resolved_hints(cls) -> dict:
    import typing

    try:
        return typing.get_type_hints(cls)
    except Exception:  # an unresolvable annotation: no nested conversion for it
        return {}


def parse(cls: type[T], command: type, argv: list[str] | None, *, prog: str, description: str,
          load: Callable[[dict], Any] | None = None) -> tuple[T, Any]:
    """Parse ``argv`` into (config, command options). ``command`` is a dataclass of the
    command's own flags; the config's fields are flags at the top level. ``--config FILE``
    is read first (``load`` turns its dict into a config; default: ``config_from_dict``)."""
    import tyro

    argv = list(sys.argv[1:] if argv is None else argv)
    base = cls()
    if "--config" in argv:
        i = argv.index("--config")
        if i + 1 >= len(argv):
            raise ConfigFileError("--config needs a file (a saved run config, .json or .yaml)")
        data = read_config_file(argv[i + 1])
        base = (load or (lambda d: config_from_dict(cls, d)))(data)
        del argv[i:i + 2]

    config_help = ("a saved run config (.json or .yaml, e.g. a run folder's config file): its values replace the "
                   "defaults below; flags given with it override single fields")
    _Args = dataclasses.make_dataclass("_Args", [
        ("opts", Annotated[command, tyro.conf.arg(name="")]),
        ("cfg", Annotated[cls, tyro.conf.arg(name="")]),
        ("config", Annotated[str | None, tyro.conf.arg(help=config_help, metavar="FILE")], dataclasses.field(default=None)),
    ], frozen=True)
    parsed = tyro.cli(_Args, args=argv, default=_Args(opts=command(), cfg=base), prog=prog, description=description,
                      config=(tyro.conf.FlagCreatePairsOff,))
    return parsed.cfg, parsed.opts
