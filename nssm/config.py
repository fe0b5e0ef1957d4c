"""The configuration schema as the single source of stage parameters.

``workflow/schemas/config.schema.yaml`` documents every key. This module validates a config
against it with messages that name the offending key, fills defaults, resolves a stage's
parameters for one dataset (global section + the dataset's overrides), and turns a stage
section into command-line flags, so the stage scripts and the Snakemake rules agree on names.
"""

from __future__ import annotations

import argparse
import copy
import json
import shlex
from functools import lru_cache
from pathlib import Path

from nssm.errors import ConfigError

SCHEMA_PATH = Path(__file__).resolve().parents[1] / "workflow" / "schemas" / "config.schema.yaml"


@lru_cache(maxsize=1)
def load_schema() -> dict:
    import yaml

    if not SCHEMA_PATH.is_file():
        raise ConfigError(f"config schema not found at {SCHEMA_PATH}; nssm must run from its source tree")
    return yaml.safe_load(SCHEMA_PATH.read_text())


def section_schema(section: str) -> dict:
    props = load_schema()["properties"]
    if section not in props or props[section].get("type") != "object" or section == "datasets":
        raise ConfigError(f"unknown stage section '{section}'")
    return props[section]


def section_defaults(section: str) -> dict:
    return {k: copy.deepcopy(v.get("default")) for k, v in section_schema(section).get("properties", {}).items()}


def _format_error(error) -> str:
    where = ".".join(str(p) for p in error.absolute_path) or "(top level)"
    return f"config key '{where}': {error.message}"


def _validator(schema: dict):
    import jsonschema

    return jsonschema.Draft7Validator(schema)


def validate_config(config: dict) -> dict:
    """Validate a whole config; return a copy with every default filled in.

    Raises ConfigError listing every problem, each with the dotted key it concerns.
    """
    schema = load_schema()
    config = _coerce(copy.deepcopy(config), schema)
    errors = sorted(_validator(schema).iter_errors(config), key=lambda e: list(e.absolute_path))
    if errors:
        raise ConfigError("invalid configuration:\n  " + "\n  ".join(_format_error(e) for e in errors))
    resolved = copy.deepcopy(config)
    for key, prop in schema["properties"].items():
        if key not in resolved and "default" in prop:
            resolved[key] = copy.deepcopy(prop["default"])
        if prop.get("type") == "object" and "properties" in prop:
            for sub, subprop in prop["properties"].items():
                resolved[key].setdefault(sub, copy.deepcopy(subprop.get("default")))
    for name, entry in resolved.get("datasets", {}).items():
        entry.setdefault("limit", 0)
        entry.setdefault("overrides", {})
        for section, values in entry["overrides"].items():
            if schema["properties"].get(section, {}).get("type") != "object" or section == "datasets":
                raise ConfigError(f"config key 'datasets.{name}.overrides.{section}': not a stage section")
            validate_section(section, {**resolved[section], **values}, f"datasets.{name}.overrides.{section}")
    for name in run_datasets(resolved):
        if name not in resolved.get("datasets", {}):
            known = ", ".join(sorted(resolved.get("datasets", {}))) or "none"
            raise ConfigError(f"config key 'run': dataset '{name}' is not defined under 'datasets' (defined: {known})")
    return resolved


def _coerce(value, schema: dict):
    """Turn strings into the numbers/booleans the schema asks for.

    Snakemake's ``--config key={a: 7}`` parses nested values as strings; without this, every
    nested command-line override would be a type error. A string that does not parse stays a
    string and is reported by the validator.
    """
    kind = schema.get("type")
    if isinstance(value, dict):
        props = schema.get("properties", {})
        extra = schema.get("additionalProperties")
        for key, sub in value.items():
            sub_schema = props.get(key) or (extra if isinstance(extra, dict) else None)
            if isinstance(sub_schema, dict) and "$ref" in sub_schema:
                sub_schema = load_schema()["definitions"][sub_schema["$ref"].rsplit("/", 1)[1]]
            if sub_schema:
                value[key] = _coerce(sub, sub_schema)
        return value
    if isinstance(value, list) and isinstance(schema.get("items"), dict):
        return [_coerce(v, schema["items"]) for v in value]
    if isinstance(value, str):
        try:
            if kind == "integer":
                return int(value)
            if kind == "number":
                return float(value)
        except ValueError:
            return value
        if kind == "boolean" and value.lower() in ("true", "false"):
            return value.lower() == "true"
    return value


def validate_section(section: str, values: dict, where: str) -> None:
    """Check ``values`` against the schema of config section ``section``; raises :class:`ConfigError`
    naming each bad key as ``where.key``."""
    errors = list(_validator(section_schema(section)).iter_errors(values))
    if errors:
        lines = [f"config key '{where}.{'.'.join(map(str, e.absolute_path))}': {e.message}" for e in errors]
        raise ConfigError("invalid configuration:\n  " + "\n  ".join(lines))


def run_datasets(config: dict) -> list[str]:
    return [name.strip() for name in str(config.get("run", "")).split(",") if name.strip()]


def stage_params(config: dict, section: str, dataset: str | None = None) -> dict:
    """Resolved parameters of a stage section for one dataset (defaults < global < overrides)."""
    params = section_defaults(section)
    params.update(config.get(section, {}) or {})
    if dataset is not None:
        params.update(config["datasets"][dataset].get("overrides", {}).get(section, {}))
    return params


def config_warnings(config: dict) -> list[str]:
    """Settings of a resolved config that are valid but likely not what the user wants, one line each."""
    # distill-map's default iterations are those its map was measured at as a final map; fewer (FAUST's
    # override) only guide refine-map (workflow/schemas/config.schema.yaml, distill_map.iterations)
    standalone = section_defaults("distill_map")
    out = []
    for name in run_datasets(config):
        iterations = stage_params(config, "distill_map", name)["iterations"]
        if not stage_params(config, "refine_map", name)["enabled"] and iterations < standalone["iterations"]:
            out.append(f"dataset '{name}': refine_map.enabled is false, so distill-map's map is the final map, but "
                       f"distill_map.iterations is {iterations}, a rough guide for refine-map; set it to the "
                       f"default's {standalone['iterations']} (and distill_map.outlier_every to "
                       f"{standalone['outlier_every']}) for a map that stands alone")
    return out


def to_flags(params: dict) -> str:
    """Parameters as the stage CLI's flags (shell-quoted); inverse of :func:`add_stage_arguments`."""
    out = []
    for key, value in sorted(params.items()):
        flag = "--" + key.replace("_", "-")
        if isinstance(value, bool):
            out.append(flag if value else "--no-" + key.replace("_", "-"))
        elif isinstance(value, list):
            out.append(flag)
            out.extend(shlex.quote(json.dumps(v) if not isinstance(v, str) else v) for v in value)
            if not value:
                out[-1] = flag  # an empty list: the flag alone
        else:
            out += [flag, shlex.quote(str(value))]
    return " ".join(out)


_TYPES = {"integer": int, "number": float, "string": str}


def add_stage_arguments(parser: argparse.ArgumentParser, section: str) -> None:
    """Add one flag per key of a stage section, with the schema's type, default and description."""
    group = parser.add_argument_group(f"parameters (config section '{section}')")
    for key, prop in section_schema(section).get("properties", {}).items():
        flag = "--" + key.replace("_", "-")
        default = prop.get("default")
        help_text = prop.get("description", "").strip().replace("%", "%%")
        kind = prop.get("type")
        if kind == "boolean":
            group.add_argument(flag, dest=key, action=argparse.BooleanOptionalAction, default=default,
                               help=f"{help_text} (default: {default})")
        elif kind == "array":
            item_type = _TYPES.get(prop.get("items", {}).get("type"), str)
            group.add_argument(flag, dest=key, nargs="*", type=item_type, default=default,
                               help=f"{help_text} (default: {default})")
        else:
            group.add_argument(flag, dest=key, type=_TYPES.get(kind, str), default=default,
                               choices=prop.get("enum"), metavar=None if "enum" in prop else kind.upper(),
                               help=f"{help_text} (default: {default})")


def params_from_args(args: argparse.Namespace, section: str) -> dict:
    """Collect a stage section's parameters from parsed flags and validate them."""
    params = {key: getattr(args, key) for key in section_schema(section).get("properties", {})}
    validate_section(section, params, section)
    return params


def markdown() -> str:
    """Reference of every config key, generated from the schema (docs/config.md)."""
    schema = load_schema()
    lines = [
        "# Configuration reference",
        "",
        "<!-- Generated by `python -m nssm.config > docs/config.md`; tests/test_config.py checks it. -->",
        "",
        "Every key of `config.yaml`, from `workflow/schemas/config.schema.yaml`. Unknown keys and wrong",
        "types stop the workflow with the dotted key named. Stage sections are also the flags of the",
        "stage scripts (`--key-name`), and can be overridden per dataset under `datasets.<name>.overrides`.",
        "",
        "## Top level",
        "",
        "| key | type | default | meaning |",
        "|---|---|---|---|",
    ]

    def row(key, prop):
        default = f"`{json.dumps(prop['default'])}`" if "default" in prop else "required"
        kind = prop.get("type", "object")
        if "enum" in prop:
            kind += " (" + " / ".join(map(str, prop["enum"])) + ")"
        text = " ".join(str(prop.get("description", "")).split())
        return f"| `{key}` | {kind} | {default} | {text} |"

    sections = []
    for key, prop in schema["properties"].items():
        if "properties" in prop:
            sections.append((key, prop))
        else:
            lines.append(row(key, prop))
    lines += ["", "### A dataset entry (`datasets.<name>`)", "", "| key | type | default | meaning |", "|---|---|---|---|"]
    lines += [row(k, p) for k, p in schema["definitions"]["dataset"]["properties"].items()]
    for key, prop in sections:
        lines += ["", f"## `{key}`", "", " ".join(prop.get("description", "").split()), ""]
        lines += ["| key | type | default | meaning |", "|---|---|---|---|"]
        lines += [row(k, p) for k, p in prop["properties"].items()]
    return "\n".join(lines) + "\n"


def typed_params(cls, params: dict):
    """The dataclass ``cls`` from a section's resolved parameters: its fields are named as the schema's keys,
    so each field takes the key of its name; fields the schema does not have keep their defaults."""
    import dataclasses

    return cls(**{f.name: params[f.name] for f in dataclasses.fields(cls) if f.name in params})


if __name__ == "__main__":
    print(markdown(), end="")
