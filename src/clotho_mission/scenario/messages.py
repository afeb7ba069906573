"""How input problems are worded, for every file the tool reads (scenario and fleet files).

One format: ``file: key.path: what was expected, got what`` (the loader adds ``(line N)``).

- Schema validators raise :func:`fail` (``expected <expect>, got <value>``) or :func:`missing`
  (``required key is missing<detail>``); a validator with several problems raises them together
  with :func:`raise_all`. Either may name a sub key (``at``) below the model that raised it.
- :func:`describe` turns one pydantic error of any kind into ``(key path, message)``, in the
  user's words: values as written (:func:`show`), "did you mean" for unknown keys and choices.
"""

from __future__ import annotations

import difflib
import json
from collections.abc import Iterable, Sequence
from typing import Any, get_args

from pydantic import BaseModel, RootModel, ValidationError
from pydantic_core import InitErrorDetails, PydanticCustomError

Loc = tuple[str | int, ...]

#: names people write for our keys that difflib would not match
ALIASES = {
    "latitude": "lat",
    "longitude": "lon",
    "lng": "lon",
    "long": "lon",
    "x": "east",
    "y": "north",
    "alt_m": "alt",
    "heading": "start_heading",
    "zones": "no_fly_zones",
    "nfz": "no_fly_zones",
    "obstacles": "no_fly_zones",
    "uavs": "vehicles",
    "aircrafts": "aircraft",
    "turn_radius": "min_turn_radius",
    "r_safe": "safety_distance",
    "roll_rate": "bank_rate_max_deg_s",
    "wind_speed": "speed",
    "direction": "from_deg",
    "temperature": "temperature_c",
}

#: the pydantic location part of a mapping's key (a dict key that failed its own validation)
DICT_KEY = "[key]"


# --------------------------------------------------------------------------------------------
# what validators raise


def fail(
    expect: str, *, got: str | None = None, suggest: str | None = None, at: Loc = ()
) -> PydanticCustomError:
    """``expected <expect>, got <got or the value>``, optionally at a sub key ``at``."""
    ctx: dict[str, Any] = {"expect": expect}
    if got is not None:
        ctx["got"] = got
    if suggest:
        ctx["suggest"] = suggest
    if at:
        ctx["at"] = at
    return PydanticCustomError("clotho", "expected {expect}", ctx)


def missing(detail: str = "", *, at: Loc = ()) -> PydanticCustomError:
    """``required key is missing<detail>`` at the sub key ``at`` (detail: ``": give .."``)."""
    ctx: dict[str, Any] = {"detail": detail, "at": at}
    return PydanticCustomError("clotho_missing", "required key is missing{detail}", ctx)


def raise_all(
    title: str,
    errors: Sequence[PydanticCustomError],
    value: Any,
    *,
    earlier: ValidationError | None = None,
) -> None:
    """Raise ``errors`` (and those of ``earlier``) at once; nothing when there are none.

    pydantic prefixes each with the location of the model that called the validator.
    """
    if earlier is None and len(errors) == 1:
        raise errors[0]
    details = [InitErrorDetails(type=e, loc=(), input=value) for e in errors]
    for err in earlier.errors(include_url=False) if earlier is not None else ():
        kind = err["type"]
        ctx = err.get("ctx") or {}
        detail = InitErrorDetails(
            type=PydanticCustomError(kind, err["msg"], ctx) if kind.startswith("clotho") else kind,
            loc=tuple(err["loc"]),
            input=err.get("input"),
        )
        if ctx and not kind.startswith("clotho"):
            detail["ctx"] = ctx
        details.append(detail)
    if details:
        raise ValidationError.from_exception_data(title, details)


# --------------------------------------------------------------------------------------------
# pydantic errors -> (key path, message)


def describe(model: type[BaseModel], err: Any) -> tuple[Loc, str]:
    """One pydantic error (from ``model``) as its location and a message in the user's terms."""
    kind = err["type"]
    ctx = err.get("ctx") or {}
    loc: Loc = tuple(part for part in err["loc"] if part != DICT_KEY) + tuple(ctx.get("at", ()))
    got = show(err.get("input"))
    if kind == "clotho":
        text = f"expected {ctx.get('expect', '?')}, got {ctx.get('got', got)}"
        if ctx.get("suggest"):
            text += f"; did you mean {ctx['suggest']}?"
        return loc, text
    if kind == "clotho_missing":
        return loc, f"required key is missing{ctx.get('detail', '')}"
    if kind == "missing":
        return loc, "required key is missing"
    if kind == "extra_forbidden":
        key = str(loc[-1])
        options = fields_at(model, loc[:-1])
        best = suggest(key, options)
        if best:
            return loc, f'unknown key "{key}"; did you mean "{best}"?'
        return loc, f'unknown key "{key}"; expected one of: {", ".join(options)}'
    if kind in ("model_type", "model_attributes_type", "dict_type"):
        return loc, f"expected a mapping of keys to values, got {got}"
    if kind in ("list_type", "tuple_type"):
        return loc, f"expected a list, got {got}"
    return loc, f"{err['msg']}, got {got}"


def key_path(loc: Iterable[str | int]) -> str:
    """('vehicles', 2, 'start_heading') -> 'vehicles[2].start_heading'."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else str(part)
    return out


def show(value: Any) -> str:
    """A value as the user wrote it (JSON-ish), shortened."""
    if isinstance(value, float) and value.is_integer() and abs(value) < 1e15:
        return str(int(value))
    try:
        text = json.dumps(value, ensure_ascii=False, default=str, separators=(", ", ": "))
    except (TypeError, ValueError):
        text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def model_in(annotation: Any) -> type[BaseModel] | None:
    stack = [annotation]
    while stack:
        item = stack.pop()
        if isinstance(item, type) and issubclass(item, BaseModel):
            return item
        stack.extend(get_args(item))
    return None


def fields_at(model: type[BaseModel], loc: Sequence[str | int]) -> list[str]:
    """The keys allowed at ``loc`` inside ``model`` (for "did you mean").

    A part that is not a field of the model at hand is a list index or a mapping key (a vehicle
    id in a fleet file) and stays at that model.
    """
    cls: type[BaseModel] | None = _unwrap(model)
    for part in loc:
        assert cls is not None
        info = cls.model_fields.get(part) if isinstance(part, str) else None
        if info is None:
            continue
        cls = _unwrap(model_in(info.annotation))
        if cls is None:
            return []
    return list(cls.model_fields) if cls is not None else []


def _unwrap(model: type[BaseModel] | None) -> type[BaseModel] | None:
    """A RootModel's item model (a list of bands: the band), else the model itself."""
    if model is not None and issubclass(model, RootModel):
        return model_in(model.model_fields["root"].annotation)
    return model


def suggest(word: str, options: Sequence[str]) -> str | None:
    alias = ALIASES.get(word.lower())
    if alias in options:
        return alias
    close = difflib.get_close_matches(word, options, n=1, cutoff=0.6)
    return close[0] if close else None
