"""Options as types: frozen dataclasses whose fields carry their own rules.

Every user-settable group of values in `pacing` (a solver's options, the
physics `Model`, a `Rider`, the course cleaning) is a frozen dataclass
built on `Options`, with each field declared by `option`: its help, its
unit, its physical bounds, its choices.  From that one declaration

* the dataclass validates itself on construction (`Options.__post_init__`,
  through `pacing.validate.check_number`), so a value out of bounds is an
  `InputError` however it arrives;
* `Options.from_mapping` builds it from a plain mapping (a TOML table, a
  form) and refuses an unknown key, naming it (scipy's
  ``_check_unknown_options`` warns; we refuse);
* the front ends derive their inputs: the CLI's flags (`pacing.cli.args`),
  the batch manifest's schema (`pacing.batch.manifest`) and the web form
  (`pacing.web.app`), so no option is spelled out twice.
"""
from __future__ import annotations

import dataclasses
import types
from dataclasses import dataclass, fields
from typing import Any, ClassVar

from .errors import InputError
from .validate import check_number

KINDS = ("float", "int", "bool", "str", "choice", "mapping", "any")


@dataclass(frozen=True)
class Spec:
    """The rules of one option field.

    Attributes
    ----------
    help : str
        One line for ``--help`` and forms, without the unit.
    unit : str
        The unit, as written in brackets (``"W"``, ``"m/s"``; ``"-"`` for a
        ratio; ``""`` for none).
    kind : str
        One of `KINDS`.
    low, high : float or None
        Physical bounds (open with `low_open` / `high_open`).
    choices : tuple or None
        The allowed values of a ``"choice"``.
    nullable : bool
        Whether None ("the default of the method") is allowed.
    flag : str or None
        The CLI flag when it is not ``--field-name``; ``""``: no flag.
    label : str
        A short label for forms.
    cli_kind : str or None
        How the CLI reads an ``"any"`` field (``"int"``, ``"float"``, ``"choice"``).
    cli_unit, cli_scale : str or None, float
        The unit the CLI flag takes when it is not `unit`, and the factor to
        `unit` (``--max-speed-kmh``: ``"km/h"``, 1 / 3.6).
    """

    help: str
    unit: str = ""
    kind: str = "float"
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple | None = None
    nullable: bool = False
    flag: str | None = None
    label: str = ""
    cli_kind: str | None = None
    cli_unit: str | None = None
    cli_scale: float = 1.0

    def check(self, value, name: str):
        """`value` validated and normalised (int to float, mappings read-only), or `InputError`."""
        if value is None:
            if self.nullable:
                return None
            raise InputError(f"{name} must be given, got None")
        if self.kind == "bool":
            if not isinstance(value, bool):
                raise InputError(f"{name} must be true or false, got {value!r}")
            return value
        if self.kind in ("float", "int"):
            return check_number(value, name, low=self.low, high=self.high, low_open=self.low_open,
                                high_open=self.high_open, integer=self.kind == "int", unit=self.unit)
        if self.kind == "choice":
            if not isinstance(value, str) or value not in self.choices:
                raise InputError(f"{name} must be one of {', '.join(map(str, self.choices))}, got {value!r}")
            return value
        if self.kind == "str":
            if not isinstance(value, str):
                raise InputError(f"{name} must be a string, got {value!r}")
            return value
        if self.kind == "mapping":
            if not isinstance(value, (dict, types.MappingProxyType)):
                raise InputError(f"{name} must be a table of key = value, got {value!r}")
            return types.MappingProxyType(dict(value))
        return value  # "any": the owner checks it

    @property
    def unit_text(self) -> str:
        """`` [W]`` or ``""``."""
        return f" [{self.unit}]" if self.unit and self.unit != "-" else ""


def option(default, help: str, *, kind: str | None = None, **rules) -> Any:
    """A dataclass field with its `Spec` (see the module doc).

    The kind is taken from the default when not given (bool, int, float,
    str; ``"choice"`` when `choices` are given); a None default makes the
    field nullable.
    """
    if kind is None:
        if "choices" in rules:
            kind = "choice"
        elif isinstance(default, bool):
            kind = "bool"
        elif isinstance(default, int):
            kind = "int"
        elif isinstance(default, float):
            kind = "float"
        elif isinstance(default, str):
            kind = "str"
        else:
            raise TypeError(f"option(default={default!r}) needs an explicit kind")
    if kind not in KINDS:
        raise TypeError(f"unknown option kind {kind!r}")
    if "choices" in rules:
        rules["choices"] = tuple(rules["choices"])
    rules.setdefault("nullable", default is None)
    return dataclasses.field(default=default, metadata={"spec": Spec(help=help, kind=kind, **rules)})


class Options:
    """Base of the option dataclasses (decorate the subclass with ``@dataclass(frozen=True)``).

    `label` names the group in messages (``"nlp option"``).
    """

    label: ClassVar[str] = "option"

    def __post_init__(self):
        for f in fields(self):
            spec = f.metadata.get("spec")
            if spec is not None:
                object.__setattr__(self, f.name, spec.check(getattr(self, f.name), self._name_of(f.name)))
        self._check()

    def _name_of(self, key: str) -> str:
        """How a message names field `key` (subclasses add the rider's name, say)."""
        return f"{self.label} {key}"

    def _check(self) -> None:
        """Rules between fields (subclasses override)."""

    @classmethod
    def specs(cls) -> dict[str, Spec]:
        """The `Spec` of every option field, in declaration order."""
        return {f.name: f.metadata["spec"] for f in fields(cls) if "spec" in f.metadata}

    @classmethod
    def check_keys(cls, keys, where: str = "") -> None:
        """`InputError` naming the first unknown key, with the known ones."""
        known = [f.name for f in fields(cls) if f.init]
        unknown = [k for k in keys if k not in known]
        if unknown:
            prefix = f"{where}: " if where else ""
            raise InputError(f"{prefix}unknown {cls.label}{'s' if len(unknown) > 1 else ''} "
                             f"{', '.join(map(repr, unknown))}; expected one of {', '.join(known)}")

    @classmethod
    def from_mapping(cls, data, where: str = "", base=None):
        """An instance from a mapping of field names: `base` (default: the defaults) with them changed."""
        if data is None:
            data = {}
        if not isinstance(data, (dict, types.MappingProxyType)):
            raise InputError(f"{where + ': ' if where else ''}{cls.label}s must be a table, got {data!r}")
        cls.check_keys(data, where)
        try:
            return dataclasses.replace(base, **data) if base is not None else cls(**data)
        except InputError as exc:
            if where:
                raise InputError(f"{where}: {exc}") from None
            raise

    @classmethod
    def make(cls, options=None, **values):
        """`options` (an instance, a mapping or None) with `values` changed; unknown keys refused."""
        if isinstance(options, cls):
            cls.check_keys(values)
            return dataclasses.replace(options, **values) if values else options
        if options is not None and not isinstance(options, (dict, types.MappingProxyType)):
            raise InputError(f"{cls.label}s must be a {cls.__name__} or a mapping, got {type(options).__name__}")
        merged = dict(options or {})
        merged.update(values)
        return cls.from_mapping(merged)

    def __reduce__(self):  # picklable, although mapping fields are read-only views
        return (_rebuild, (type(self), self.to_dict()))

    def replace(self, **changes):
        """A copy with some fields changed (validated again)."""
        self.check_keys(changes)
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """Plain values (mappings as dicts), for JSON and TOML."""
        out = {}
        for f in fields(self):
            value = getattr(self, f.name)
            out[f.name] = dict(value) if isinstance(value, types.MappingProxyType) else value
        return out

    def changed(self) -> dict:
        """The fields that differ from the class defaults."""
        default = type(self)()
        return {k: v for k, v in self.to_dict().items() if v != getattr(default, k)}


def _rebuild(cls, values: dict):
    return cls(**values)
