"""Scenarios: a YAML file or text, with overrides, resolved by the C++ loader."""

from __future__ import annotations

import json
import math
import os
from typing import Any, List, Optional, Sequence, Tuple, Union

from . import _cas


def yaml_value(value: Any) -> str:
    """``value`` as the YAML text of a ``--set KEY=VALUE`` override.

    A str is passed as it is (``"[1, 2]"`` is a list, as on the command line);
    numbers, bools, lists, tuples and dicts are written as YAML flow text.
    """
    if isinstance(value, str):
        return value
    if hasattr(value, "tolist"):  # numpy scalars and arrays
        value = value.tolist()
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            return {math.inf: ".inf", -math.inf: "-.inf"}.get(value, ".nan")
        return repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(yaml_value(v) if not isinstance(v, str) else json.dumps(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}: {yaml_value(v) if not isinstance(v, str) else json.dumps(v)}"
                               for k, v in value.items()) + "}"
    if value is None:
        return "null"
    raise TypeError(f"cannot write {type(value).__name__} {value!r} as a scenario value")


class Scenario:
    """A scenario: its source (a file or YAML text) and overrides, validated.

    Every change is validated by the loader the programs use: a bad key or
    value raises ValueError with the message ``cas_sim`` prints for it.
    """

    def __init__(self, *, path: Optional[str] = None, text: Optional[str] = None, origin: str = "<string>",
                 overrides: Sequence[str] = (), allow_large: bool = False) -> None:
        if (path is None) == (text is None):
            raise TypeError("Scenario: give exactly one of path= and text= (or use Scenario.load / from_yaml)")
        self._path = None if path is None else os.fspath(path)
        self._text = text
        self._origin = origin
        self._overrides: List[str] = list(overrides)
        self._allow_large = allow_large
        self._resolved = self._resolve(self._overrides)

    @classmethod
    def load(cls, path: "str | os.PathLike[str]", *, allow_large: bool = False) -> "Scenario":
        """The scenario of a YAML file (its name is the file's stem)."""
        return cls(path=os.fspath(path), allow_large=allow_large)

    @classmethod
    def from_yaml(cls, text: str, *, origin: str = "<string>", allow_large: bool = False) -> "Scenario":
        """A scenario from YAML text (empty text: the defaults). ``origin`` names it in messages."""
        return cls(text=text, origin=origin, allow_large=allow_large)

    def _resolve(self, overrides: Sequence[str]) -> _cas.Scenario:
        if self._path is not None:
            return _cas.load_scenario(self._path, list(overrides), self._allow_large)
        return _cas.parse_scenario(self._text or "", self._origin, list(overrides), self._allow_large)

    def set(self, key: str, value: Any) -> "Scenario":
        """Sets a dotted key (``cas_sim --set KEY=VALUE``) and returns self.

        Raises ValueError (the loader's message) and leaves the scenario
        unchanged if the key or the value is bad."""
        override = f"{key}={yaml_value(value)}"
        resolved = self._resolve(self._overrides + [override])
        self._overrides.append(override)
        self._resolved = resolved
        return self

    def copy(self) -> "Scenario":
        """An independent copy (its own overrides)."""
        c = Scenario.__new__(Scenario)
        c.__dict__.update(self.__dict__)
        c._overrides = list(self._overrides)
        return c

    def with_overrides(self, overrides: Sequence[Union[str, Tuple[str, str]]]) -> _cas.Scenario:
        """The resolved C++ scenario with more ``KEY=VALUE`` overrides (self unchanged)."""
        return self._resolve(self._overrides + list(overrides))

    @property
    def resolved(self) -> _cas.Scenario:
        """The resolved C++ scenario (what a run uses)."""
        return self._resolved

    @property
    def overrides(self) -> List[str]:
        """The ``KEY=VALUE`` overrides applied to the source, in order."""
        return list(self._overrides)

    @property
    def name(self) -> str:
        """The file's stem (``scenario`` for text): names results as cas_sim does."""
        return self._resolved.name

    @property
    def seed(self) -> int:
        return self._resolved.seed

    @property
    def steps(self) -> int:
        return self._resolved.steps

    @property
    def strategy(self) -> str:
        return self._resolved.strategy

    def to_dict(self) -> dict:
        """Every key of the resolved scenario, defaults included, as nested dicts and lists."""
        return self._resolved.to_dict()

    def to_yaml(self) -> str:
        """The resolved scenario as YAML, every key written; from_yaml of it gives the same scenario."""
        return self._resolved.to_yaml()

    def __getitem__(self, key: str) -> Any:
        """A dotted key of the resolved scenario: ``s["robots"]``, ``s["channel.snr_threshold_db"]``."""
        node: Any = self.to_dict()
        for part in key.split("."):
            if not isinstance(node, dict) or part not in node:
                raise KeyError(key)
            node = node[part]
        return node

    def __setitem__(self, key: str, value: Any) -> None:
        self.set(key, value)

    def __repr__(self) -> str:
        src = self._path if self._path is not None else self._origin
        return f"<cas.Scenario {self.name!r} from {src}, {len(self._overrides)} overrides>"


def known_strategies() -> List[str]:
    """The planner strategies of the registry (planner.strategy)."""
    return list(_cas.known_strategies())
