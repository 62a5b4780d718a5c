"""The base of every stage's config schema (pydantic): strict types, unknown keys rejected, immutable, and every
way of changing a value validated.

Each stage declares its config table as a subclass in its own ``config`` module; that class is the only place
the stage's defaults live (library functions take the config object, or read a default with
:meth:`StageConfig.default`). Field descriptions are the one-line comments shown in ``mitori init`` configs.

A value changes in three ways, and each validates: a config file or ``--set`` override (:func:`validate_table`),
and a programmatic copy, ``conf.model_copy(update={...})`` (pydantic's own skips validation; this one does not,
and takes dotted keys such as ``"fit.loss"`` for nested tables). Problems are :class:`~base.errors.ConfigError`
naming the key, with a "did you mean" hint for an unknown one.
"""

from __future__ import annotations

import difflib
import os
from typing import Any

from pydantic import BaseModel, ConfigDict, ValidationError

from base.errors import ConfigError

#: Names of motions (trials) in run configs and teaching sets: letters, digits, ``_ - .``.
NAME_PATTERN = r"^[A-Za-z0-9_.\-]+$"


class StageConfig(BaseModel):
    """A config table: every field has a default, a type, a range where it makes sense, and a description."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, validate_default=True)

    @classmethod
    def default(cls, name: str):
        """The schema's default of field ``name`` (for a library function that was given None)."""
        field = cls.model_fields[name]
        return field.get_default(call_default_factory=True)

    def model_copy(self, *, update: dict[str, Any] | None = None, deep: bool = False):
        """A copy with ``update`` applied, **validated** like a config file (pydantic's ``model_copy`` is not).

        Keys may be dotted (``"fit.loss"``) to change one key of a nested table; a dict value for a nested table
        is merged into it. Raises :class:`~base.errors.ConfigError` naming the bad key.
        """
        if not update:
            return super().model_copy(deep=deep)
        data = self._as_given()
        for key, value in update.items():
            _merge(data, key.split("."), value)
        return validate_table(type(self), data, f"{type(self).__name__} update")

    def _as_given(self) -> dict[str, Any]:
        """``{field: value}`` with nested tables as dicts (so dotted updates can reach into them)."""
        return {name: value._as_given() if isinstance(value, StageConfig) else _copied(value)
                for name, value in ((n, getattr(self, n)) for n in type(self).model_fields)}


def _copied(value):
    """``value`` with its dicts copied (recursively), so that merging an update never changes the original."""
    return {k: _copied(v) for k, v in value.items()} if isinstance(value, dict) else value


def _merge(data: dict, path: list[str], value) -> None:
    head, rest = path[0], path[1:]
    if not rest:
        if isinstance(value, dict) and isinstance(data.get(head), dict):
            for k, v in value.items():
                _merge(data[head], [k], v)
        else:
            data[head] = value
        return
    child = data.setdefault(head, {})
    if not isinstance(child, dict):
        raise ConfigError(f"{'.'.join(path)}: {head!r} is a value, not a table")
    _merge(child, rest, value)


def _model_at(root: type[BaseModel], loc: tuple) -> type[BaseModel] | None:
    """The config class that holds the key at ``loc`` (a pydantic error location), starting from ``root``."""
    model: type[BaseModel] = root
    for part in loc[:-1]:
        if part.isdigit():  # an index into a list of tables, e.g. inputs.trials.0
            continue
        annotation = getattr(model.model_fields.get(part), "annotation", None)
        annotation = next(iter(getattr(annotation, "__args__", ())), annotation)  # list[Trial] -> Trial
        if not (isinstance(annotation, type) and issubclass(annotation, BaseModel)):
            return None
        model = annotation
    return model


def describe_error(root: type[BaseModel], error: dict, prefix: tuple[str, ...] = ()) -> str:
    """One line for a pydantic error of ``root``: the dotted key and the problem (or a "did you mean" hint)."""
    loc = tuple(str(p) for p in error["loc"])
    key = ".".join(prefix + loc)
    if error["type"] == "extra_forbidden":
        model = _model_at(root, loc)
        known = list(model.model_fields) if model else []
        close = difflib.get_close_matches(loc[-1], known, n=1)
        hint = f" (did you mean {'.'.join(prefix + loc[:-1] + (close[0],))!r}?)" if close else (
            f" (known keys: {', '.join(known)})" if known else "")
        return f"unknown key {key!r}{hint}"
    got = error.get("input")
    return f"{key}: {error['msg']} (got {got!r})" if not isinstance(got, dict) else f"{key}: {error['msg']}"


def validate_table(model: type[BaseModel], doc: dict, source: str | os.PathLike | None = None,
                   prefix: tuple[str, ...] = ()):
    """``model`` validated from ``doc``; ``ConfigError`` naming ``source`` and the first bad key otherwise.

    Args:
        model: the schema class.
        doc: the table as parsed (TOML) or assembled (overrides, updates).
        source: the file or origin named in the message.
        prefix: the table's own key in the run config (``("triangulate",)``), for dotted names in messages.
    """
    try:
        return model.model_validate(doc)
    except ValidationError as exc:
        # an unknown key (a typo) explains the "field required" beside it: report it first
        errors = sorted(exc.errors(), key=lambda e: e["type"] != "extra_forbidden")
        more = f" (and {len(errors) - 1} more problem{'s' if len(errors) > 2 else ''})" if len(errors) > 1 else ""
        raise ConfigError(describe_error(model, errors[0], prefix) + more, source) from None
