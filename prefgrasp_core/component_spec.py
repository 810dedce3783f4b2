"""Components inside components: ``task.simulator``, a reward model's ``kernel``, a depth cloud's ``camera``.

A nested component is written like a top-level one, a table ``{type = "name", ...params}`` (or just ``"name"``,
meaning ``{type = "name"}``), and goes the same way: the registry's entry of its kind is looked up and its params
are validated by the config model that entry registered, when the config is loaded. Errors name the full dotted
path and have one format whatever the depth::

    task.simulator.type: no simulator named 'mujoko' is installed. ... Did you mean 'mujoco'?   (PluginNotFound)
    task (type 'grasping', from prefgrasp-grasping) is invalid:                                 (ConfigError)
      task.simulator.timestep: Input should be greater than 0 (simulator 'mujoco', from prefgrasp-sim-mujoco)

In a config model, annotate the field with :class:`ComponentOf` (its default from :func:`component_field`); the
validated value is a :class:`ComponentSpec`, which builds the component with :meth:`ComponentSpec.build`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import partial
from typing import Any, NoReturn

from pydantic import BaseModel, Field, ValidationError, ValidationInfo
from pydantic_core import PydanticCustomError, core_schema

from .errors import ConfigError, PluginNotFound

__all__ = [
    "ComponentSpec",
    "ComponentOf",
    "component_field",
    "resolve_component",
    "validate_config",
    "format_validation_error",
]

_NESTED = "prefgrasp_component"  # pydantic error type carrying a nested component's errors


@dataclass(frozen=True)
class ComponentSpec:
    """A resolved component: its registry ``entry`` and its validated ``config`` (None: it takes no params)."""

    kind: str
    type: str
    config: BaseModel | None
    entry: Any = field(repr=False, compare=False)

    def build(self, *args: Any, **kwargs: Any) -> Any:
        """``factory(*args, config, **kwargs)``: the factory convention of the component's kind, config last."""
        return self.entry.load()(*args, self.config, **kwargs)

    def to_spec(self) -> dict[str, Any]:
        """``{"type": name, **params}``, JSON-safe (what a config file would say)."""
        params = self.config.model_dump(mode="json") if self.config is not None else {}
        return {"type": self.type, **params}


def _split(spec: Any) -> tuple[str, dict[str, Any]]:
    if isinstance(spec, str):
        spec = {"type": spec}
    if not isinstance(spec, Mapping):
        raise ConfigError(f'must be a component name or a table {{type = "name", ...}}, got {spec!r}')
    params = dict(spec)
    type_ = params.pop("type", None)
    if not isinstance(type_, str) or not type_:
        raise ConfigError(f'needs a component name: type = "name", got {type_!r}')
    return type_, params


def _singular(kind: str) -> str:
    return kind[:-1] if kind.endswith("s") else kind


def _display_loc(loc: tuple, data: Any) -> list[str]:
    """``loc`` as a user wrote the keys: the tags pydantic adds for a discriminated union (the member's ``type``,
    e.g. ``cloud.depth.camera``) are left out, since they are not keys of the config."""
    out, node = [], data
    for part in loc:
        if isinstance(node, Mapping) and part in node:
            node = node[part]
        elif isinstance(node, list) and isinstance(part, int) and 0 <= part < len(node):
            node = node[part]
        elif (isinstance(node, str) and node == part) or (isinstance(node, Mapping) and node.get("type") == part):
            continue
        else:
            node = None
        out.append(str(part))
    return out


def _flatten(exc: ValidationError, data: Any) -> list[tuple[list[str], str, Exception | None, bool]]:
    """Every error of ``exc`` as (display loc, message, PluginNotFound or None, from a nested component),
    nested components' errors expanded."""
    out = []
    for err in exc.errors():
        loc = _display_loc(err["loc"], data)
        ctx = err.get("ctx") or {}
        if err["type"] == _NESTED:
            out += [(loc + sub, msg, plugin_error, True) for sub, msg, plugin_error, _ in ctx["errors"]]
        else:
            out.append((loc, err["msg"], None, False))
    return out


def format_validation_error(exc: ValidationError, data: Any, prefix: str = "") -> list[str]:
    """The lines ``  dotted.path: message`` of ``exc`` (raised validating ``data``), each path under ``prefix``."""
    lines = []
    for loc, msg, *_ in _flatten(exc, data):
        path = ".".join([p for p in [prefix] if p] + loc)
        lines.append(f"  {path or '(top level)'}: {msg}")
    return lines


def _registry(registry):
    if registry is None:
        from .plugins import get_registry

        registry = get_registry()
    return registry


class _Invalid(Exception):
    """Why a component spec does not resolve: ``errors`` [(loc under the spec, message, PluginNotFound or None,
    from a nested component)], and the component's ``type`` and ``entry`` once known."""

    def __init__(self, errors: list[tuple[list[str], str, Exception | None, bool]], type_: str = "", entry=None):
        super().__init__("; ".join(f"{'.'.join(loc) or '(table)'}: {msg}" for loc, msg, *_ in errors))
        self.errors = errors
        self.type = type_
        self.entry = entry


def _resolve(kind: str, spec: Any, registry, config_dir: str | None = None) -> ComponentSpec:
    try:
        type_, params = _split(spec)
    except ConfigError as exc:
        raise _Invalid([([], str(exc), None, False)]) from None
    try:
        entry = registry[kind].get(type_)
    except PluginNotFound as exc:
        raise _Invalid([(["type"], str(exc), exc, False)]) from None
    model = entry.config_model()
    if model is None:
        if params:
            raise _Invalid([([], f"{type_!r} takes no parameters, got {sorted(params)}", None, False)], type_)
        return ComponentSpec(kind, type_, None, entry)
    try:
        config = model.model_validate(params, context={"registry": registry, "config_dir": config_dir})
    except ValidationError as exc:
        raise _Invalid(_flatten(exc, params), type_, entry) from None
    return ComponentSpec(kind, type_, config, entry)


def _raise(exc: _Invalid, path: str, what: str) -> NoReturn:
    """``exc`` as the typed error of ``path``: PluginNotFound / PluginNotInstalled for a missing component, else
    ConfigError with one ``  dotted.path: message`` line per error under the header ``{path}{what} is invalid:``."""
    for loc, msg, plugin_error, _ in exc.errors:
        if plugin_error is not None:  # keeps PluginNotInstalled (also a DependencyNotInstalled)
            raise type(plugin_error)(f"{'.'.join([path] + loc)}: {msg}") from None
    lines = "\n".join(f"  {'.'.join([path] + loc)}: {msg}" for loc, msg, *_ in exc.errors)
    raise ConfigError(f"{path}{what} is invalid:\n{lines}") from None


def resolve_component(
    kind: str, spec: Any, *, registry=None, path: str, config_dir: str | None = None
) -> ComponentSpec:
    """Look ``spec`` (a name or ``{type = name, ...params}``) up in the registry's ``kind`` and validate its params
    with the entry's config model (nested components included); errors name ``path`` (see the module docstring).
    ``config_dir``: the directory of the config file, in the validation context (``info.context["config_dir"]``)
    of every model, for params that are paths relative to it.

    Raises:
        PluginNotFound / PluginNotInstalled: ``{path}.type: no ... named ...`` (or a nested component's).
        ConfigError: a malformed spec, params of a component that takes none, or params its model refuses.
    """
    try:
        return _resolve(kind, spec, _registry(registry), config_dir)
    except _Invalid as exc:
        if exc.entry is None and all(e[2] is None for e in exc.errors):  # malformed, or params for none: one error
            raise ConfigError(f"{path}: {exc.errors[0][1]}") from None
        _raise(exc, path, f" (type {exc.type!r}, from {exc.entry.distribution})" if exc.entry is not None else "")


def validate_config(model: type[BaseModel], data: Mapping[str, Any], *, registry=None, path: str) -> BaseModel:
    """``model.model_validate(data)`` with nested components looked up in ``registry`` (default: the installed
    plugins') and the errors of :func:`resolve_component` (for a component built from a dict outside a config file,
    e.g. ``GraspingTask({"simulator": "mujoco"})``)."""
    try:
        return model.model_validate(data, context={"registry": _registry(registry)})
    except ValidationError as exc:
        _raise(_Invalid(_flatten(exc, data)), path, "")


def _validate_nested(kind: str, value: Any, info: ValidationInfo) -> ComponentSpec:
    """Pydantic validator of a :func:`component_field`. Errors travel as one pydantic error of type
    ``prefgrasp_component`` whose ``errors`` the enclosing :func:`resolve_component` expands under the full path;
    a params error names the nested component it belongs to."""
    if isinstance(value, ComponentSpec) and value.kind == kind:
        return value
    try:
        context = info.context or {}
        return _resolve(kind, value, _registry(context.get("registry")), context.get("config_dir"))
    except _Invalid as exc:
        what = f" ({_singular(kind)} {exc.type!r}, from {exc.entry.distribution})" if exc.entry is not None else ""
        errors = [
            (loc, msg if deep or plugin_error is not None else msg + what, plugin_error, True)
            for loc, msg, plugin_error, deep in exc.errors
        ]
        raise PydanticCustomError(_NESTED, "{message}", {"message": str(_Invalid(errors)), "errors": errors}) from None


class ComponentOf:
    """Pydantic metadata of a config field holding a component of ``kind`` (a registry kind)::

        class GraspingConfig(StrictModel):
            simulator: Annotated[ComponentSpec, ComponentOf("simulators")] = component_field(
                "mujoco", description="grasp simulator backend")

    The field accepts ``"name"`` or ``{type = "name", ...params}`` and holds a :class:`ComponentSpec`; it dumps back
    to ``{"type": name, **params}``.
    """

    def __init__(self, kind: str):
        self.kind = kind

    def __get_pydantic_core_schema__(self, source: Any, handler: Any) -> core_schema.CoreSchema:
        return core_schema.with_info_plain_validator_function(
            partial(_validate_nested, self.kind),
            serialization=core_schema.plain_serializer_function_ser_schema(ComponentSpec.to_spec),
        )

    def __get_pydantic_json_schema__(self, schema: Any, handler: Any) -> dict[str, Any]:
        table = {
            "type": "object",
            "properties": {"type": {"type": "string"}},
            "required": ["type"],
            "additionalProperties": True,
        }
        return {"anyOf": [{"type": "string"}, table], "title": f"a registered {_singular(self.kind)}"}

    def __repr__(self) -> str:
        return f"ComponentOf({self.kind!r})"


def component_field(default: str | Mapping[str, Any], *, description: str = "") -> Any:
    """The default of a :class:`ComponentOf` field: a component name or table, validated like a given value, so an
    uninstalled default component is reported when the config is loaded."""
    return Field(default, validate_default=True, description=description)
