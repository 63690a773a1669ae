"""Settings stated once: a default lives in one dataclass field, with its flag, help and range.

Every user-facing knob is a field of a frozen dataclass made with :func:`setting`. The command
line's flags and help (``qnav_core.cli.arguments``), the Blender add-on's properties
(``blender_addon/props.py``) and report.json's ``parameters`` are all derived from those fields,
so that adding a setting is one field, and a default cannot disagree with its help text.

A setting's *name* is its flag without the dashes (``--time-budget`` is ``time_budget``): the
key it has in report.json's ``parameters`` and the add-on's property of the same name.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

from .errors import OptionsError


@dataclass(frozen=True)
class Setting:
    """What the front ends need to know about one field (kept in the field's metadata)."""

    flag: str
    """The command-line flag, e.g. ``--v-max``; its name without dashes names the setting."""
    help: str
    """One phrase; the front ends append the default."""
    unit: str = ""
    """SI unit shown in help, e.g. ``m/s``."""
    minimum: float | None = None
    maximum: float | None = None
    exclusive_minimum: bool = False
    """True: the value must be strictly above ``minimum`` (a step, a budget)."""
    choices: tuple[str, ...] | Callable[[], tuple[str, ...]] | None = None
    """Allowed words (or a function giving them, for registries filled at import time)."""
    size: int = 1
    """3 for vectors (wind): given as three numbers."""
    metavar: str | None = None
    ui: bool = True
    """Shown as a property in the Blender add-on."""
    integer: bool = False
    words: tuple[str, ...] = ()
    """Words accepted besides numbers (``--margin auto``)."""
    default_text: str | Callable[[], str] | None = None
    """How help states a default of None (what None means), e.g. "the map's margin line"; or a
    function giving it, where it names a value read from a data file (read when needed, so that
    a broken file is an error of the command that reads it, not of every import)."""
    ui_default: Any = None
    """The add-on's starting value where the field's default is None (a property needs one);
    or a function giving it, as for ``default_text``."""
    unset_by: str | None = None
    """Name of a setting that, given alone on the command line, makes this one None
    (``--iterations`` without ``--time-budget``: iterations only)."""
    switch: bool = False
    """A boolean setting, off by default: its bare flag turns it on (``--refit``). Set by
    :func:`setting` for a default of False, so that a switch is one field like any setting."""

    @property
    def name(self) -> str:
        return self.flag.lstrip("-").replace("-", "_")

    def none_means(self) -> str | None:
        """What a default of None means, in words (``default_text``)."""
        return self.default_text() if callable(self.default_text) else self.default_text

    def ui_start(self) -> Any:
        """The add-on's starting value for a default of None (``ui_default``)."""
        return self.ui_default() if callable(self.ui_default) else self.ui_default

    def allowed(self) -> tuple[str, ...] | None:
        return self.choices() if callable(self.choices) else self.choices

    def check(self, value: Any) -> None:
        """Raise OptionsError, naming the setting and its range, if ``value`` is out of it."""
        if value is None:
            return
        if self.switch:
            if not isinstance(value, bool):
                raise OptionsError(f"{self.flag}: {value!r} is not on or off (True, False)")
            return
        allowed = self.allowed()
        if allowed is not None:
            if callable(value):  # a registry entry given as the function itself
                return
            if value not in allowed:
                raise OptionsError(f"{self.flag}: {value!r} is not one of {', '.join(allowed)}")
            return
        if isinstance(value, str):
            if value not in self.words:
                raise OptionsError(f"{self.flag}: {value!r} is not a number"
                                   + (f" or {', '.join(self.words)}" if self.words else ""))
            return
        for v in (value if self.size > 1 else (value,)):
            if not math.isfinite(v):
                raise OptionsError(f"{self.flag}: {v} is not a finite number")
            low_bad = self.minimum is not None and (v <= self.minimum if self.exclusive_minimum
                                                    else v < self.minimum)
            high_bad = self.maximum is not None and v > self.maximum
            if low_bad or high_bad:
                raise OptionsError(f"{self.flag}: {v:g} is outside {self.range_text()}")

    def default_help(self, default: Any) -> str:
        """The default as help states it."""
        if default is None:
            return self.none_means() or "none"
        if isinstance(default, bool):
            return "on" if default else "off"
        if isinstance(default, tuple):
            return " ".join(f"{v:g}" for v in default)
        if isinstance(default, float):
            return f"{default:g}" + (f" {self.unit}" if self.unit else "")
        return str(default)

    def range_text(self) -> str:
        low = "" if self.minimum is None else f"{self.minimum:g} {'<' if self.exclusive_minimum else '<='} "
        high = "" if self.maximum is None else f" <= {self.maximum:g}"
        return f"{low}{self.name}{high}"


def setting(default: Any, flag: str, help: str, **meta: Any) -> Any:
    """A dataclass field with its front-end description (see :class:`Setting`)."""
    if isinstance(default, bool):
        if default:
            raise TypeError(f"{flag}: a switch is off by default (its flag turns it on)")
        meta["switch"] = True
    spec = Setting(flag=flag, help=help, **meta)
    if isinstance(default, (list, dict, set)):
        raise TypeError("use a tuple for a vector default")
    return field(default=default, metadata={"setting": spec})


def nested(cls: type) -> Any:
    """A field holding a whole group of settings (built with its own defaults)."""
    return field(default_factory=cls, metadata={"group": cls})


def spec_of(f: dataclasses.Field) -> Setting | None:
    return f.metadata.get("setting")


def walk(cls: type, prefix: tuple[str, ...] = ()) -> Iterator[tuple[tuple[str, ...], Any, Setting]]:
    """Every setting of a settings tree: (field path, field, its Setting), depth first."""
    for f in dataclasses.fields(cls):
        group = f.metadata.get("group")
        if group is not None:
            yield from walk(group, prefix + (f.name,))
        elif (spec := spec_of(f)) is not None:
            yield prefix + (f.name,), f, spec


def default_of(f: dataclasses.Field) -> Any:
    return f.default_factory() if f.default is dataclasses.MISSING else f.default


def get_path(options: Any, path: tuple[str, ...]) -> Any:
    for name in path:
        options = getattr(options, name)
    return options


def check_all(options: Any) -> None:
    """Check every setting of ``options`` against its range (called by the root's __post_init__)."""
    for path, _, spec in walk(type(options)):
        spec.check(get_path(options, path))


def parameters(options: Any) -> dict[str, Any]:
    """report.json's ``parameters``: every setting by name, vectors as lists."""
    out = {}
    for path, _, spec in walk(type(options)):
        value = get_path(options, path)
        out[spec.name] = list(value) if isinstance(value, tuple) else value
    return out


def build(cls: type, values: dict[str, Any]) -> Any:
    """The settings tree of ``cls`` with the named settings of ``values`` (name -> value) set
    and every other at its default. Unknown names are an OptionsError."""
    known = {spec.name for _, _, spec in walk(cls)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise OptionsError(f"unknown setting(s): {', '.join(unknown)}")

    def make(group: type) -> Any:
        kwargs = {}
        for f in dataclasses.fields(group):
            sub = f.metadata.get("group")
            if sub is not None:
                kwargs[f.name] = make(sub)
            elif (spec := spec_of(f)) is not None and spec.name in values:
                value = values[spec.name]
                kwargs[f.name] = tuple(value) if spec.size > 1 and value is not None else value
        return group(**kwargs)

    return make(cls)


def replace_setting(options: Any, **values: Any) -> Any:
    """A copy of a settings tree with the named settings changed (e.g. ``seed=3``)."""
    return build(type(options), {**parameters(options), **values})
