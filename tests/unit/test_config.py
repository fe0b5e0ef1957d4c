"""The schema is the single source of parameters: validation by key name, defaults, CLI flags."""

import argparse
import shlex

import pytest
import yaml

from nssm import config as cfg
from nssm.errors import ConfigError

from conftest import REPO


def repo_config():
    return yaml.safe_load((REPO / "config.yaml").read_text())


def test_repo_config_is_valid_and_complete():
    resolved = cfg.validate_config(repo_config())
    schema = cfg.load_schema()
    for section, prop in schema["properties"].items():
        if prop.get("type") == "object" and "properties" in prop:
            assert set(resolved[section]) == set(prop["properties"]), section
            # config.yaml states every stage parameter explicitly, with the schema's default
            assert resolved[section] == cfg.section_defaults(section), section


def test_every_key_is_documented():
    def walk(node, where):
        for key, prop in node.get("properties", {}).items():
            assert prop.get("description"), f"{where}{key} has no description"
            if where and "default" not in prop and key not in ("adapter", "root", "pairs"):
                raise AssertionError(f"{where}{key} has no default")
            walk(prop, f"{where}{key}.")

    walk(cfg.load_schema(), "")


@pytest.mark.parametrize(
    "patch, message",
    [
        ({"cut_slim": {"slim_iters": 5}}, "config key 'cut_slim'.*'slim_iters' was unexpected"),
        ({"cut_slim": {"slim_max_iterations": "ten"}}, "config key 'cut_slim.slim_max_iterations': 'ten' is not of type 'integer'"),
        ({"render_views": {"lights": "purple"}}, "config key 'render_views.lights'"),
        ({"tpyo": 1}, "'tpyo' was unexpected"),
        ({"run": "nope"}, "dataset 'nope' is not defined"),
        ({"datasets": {"x": {"adapter": "faust", "root": ".", "pairs": "p"}}}, "datasets.x.adapter"),
    ],
)
def test_bad_config_is_reported_by_key(patch, message):
    config = repo_config()
    for key, value in patch.items():
        if isinstance(value, dict) and isinstance(config.get(key), dict) and key != "datasets":
            config[key] = {**config[key], **value}
        elif key == "datasets":
            config[key] = {**config[key], **value}
        else:
            config[key] = value
    with pytest.raises(ConfigError, match=message):
        cfg.validate_config(config)


def test_overrides_apply_per_dataset_and_are_validated():
    config = cfg.validate_config(repo_config())
    assert cfg.stage_params(config, "intake", "shrec19")["close_holes_max_edges"] == 64
    assert cfg.stage_params(config, "intake", "faust_r")["close_holes_max_edges"] == 0
    bad = repo_config()
    bad["datasets"]["shrec19"]["overrides"] = {"intake": {"close_holes_max_edges": -1}}
    with pytest.raises(ConfigError, match="datasets.shrec19.overrides.intake.close_holes_max_edges"):
        cfg.validate_config(bad)


def test_a_short_distillation_without_refinement_is_warned_about():
    config = cfg.validate_config(repo_config())
    assert cfg.config_warnings(config) == []  # the toy run: refine-map on
    config["run"] = "faust_r,tosca_noniso"
    config["refine_map"]["enabled"] = False
    warnings = cfg.config_warnings(config)
    # FAUST's override runs a short distillation; TOSCA runs the default's standalone 2000 iterations
    assert len(warnings) == 1 and warnings[0].startswith("dataset 'faust_r': refine_map.enabled is false"), warnings
    assert "set it to the default's 2000 (and distill_map.outlier_every to 400)" in warnings[0]
    config["datasets"]["faust_r"]["overrides"]["distill_map"]["iterations"] = 2000
    assert cfg.config_warnings(config) == []


@pytest.mark.parametrize("section", ["intake", "render_views", "vit_features", "cut_slim", "overfit", "distill_map"])
def test_flags_round_trip_through_the_stage_parser(section):
    params = cfg.section_defaults(section)
    parser = argparse.ArgumentParser()
    cfg.add_stage_arguments(parser, section)
    parsed = cfg.params_from_args(parser.parse_args(shlex.split(cfg.to_flags(params))), section)
    assert parsed == params
    assert cfg.params_from_args(parser.parse_args([]), section) == params


def test_docs_config_reference_is_current():
    assert (REPO / "docs" / "config.md").read_text() == cfg.markdown(), (
        "docs/config.md is stale: run `python -m nssm.config > docs/config.md`"
    )
