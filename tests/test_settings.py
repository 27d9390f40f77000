"""One home per setting: the config schema. config.yaml, the README's table, the stage
scripts' defaults and the library's choice lists must agree with it."""

import importlib.util
from pathlib import Path

import jsonschema
import pytest
import yaml

from cagetrack import settings
from cagetrack.cage.build import REFERENCES
from cagetrack.coords.harmonic import SOLVERS
from cagetrack.export.animation import SEQUENCE_FORMATS
from cagetrack.fit.placement import STRATEGIES
from cagetrack.fit.robust import LOSSES
from cagetrack.rig.build import COORDINATES

REPO = Path(__file__).resolve().parent.parent

# (stage script, argument dest, setting)
STAGE_ARGUMENTS = [
    ("prepare_cage", "cage_vertices", "cage_vertices"),
    ("prepare_cage", "clearance", "cage_clearance"),
    ("prepare_cage", "motion", "cage_from_motion"),
    ("prepare_cage", "reference", "cage_reference"),
    ("tetrahedralize", "edge_length", "tet_edge_length"),
    ("tetrahedralize", "refinements", "tet_refinements"),
    ("tetrahedralize", "stop_energy", "tet_stop_energy"),
    ("rig", "coordinates", "coordinates"),
    ("rig", "solver", "solver"),
    ("plan_fit", "constraint_fraction", "constraint_fraction"),
    ("plan_fit", "constraint_strategy", "constraint_strategy"),
    ("plan_fit", "laplacian_weight", "laplacian_weight"),
    ("plan_fit", "calibration_frames", "weight_calibration_frames"),
    ("plan_fit", "rotations", "fit_rotations"),
    ("plan_fit", "loss", "fit_loss"),
    ("plan_fit", "huber_threshold", "fit_huber_threshold"),
    ("plan_fit", "fit_iterations", "fit_iterations"),
    ("plan_fit", "temporal_weight", "fit_temporal_weight"),
    ("plan_fit", "seed", "seed"),
    ("export", "sequence_format", "sequence_format"),
    ("report", "worst_views", "report_worst_views"),
    ("player", "camera_images", "player_images"),
    ("player", "weights", "player_weights"),
    ("track", "samples", "track_samples"),
    ("track", "temporal_shape", "track_temporal_shape"),
    ("track", "loss_factor", "track_loss_factor"),
    ("track", "edge_prior", "track_edge_prior"),
    ("track", "motion_gate", "track_motion_gate"),
    ("track", "velocity", "track_velocity"),
]


def stage_parser(name):
    spec = importlib.util.spec_from_file_location(f"stage_{name}", REPO / "stages" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)   # the scripts run main() only under __main__
    return module.parser


def test_config_yaml_is_the_schema_defaults():
    config = yaml.safe_load((REPO / "config" / "config.yaml").read_text())
    assert list(config) == list(settings.defaults())
    assert config == settings.defaults()


def test_defaults_are_valid():
    jsonschema.Draft202012Validator(settings.schema()).validate(settings.defaults())


def test_every_setting_has_a_meaning():
    for key, spec in settings.schema()["properties"].items():
        assert len(spec.get("description", "")) > 20, key


def test_readme_table_is_generated_from_the_schema():
    readme = (REPO / "README.md").read_text()
    assert settings.markdown_table() in readme, (
        "README settings table is stale: paste python -m cagetrack.settings")


@pytest.mark.parametrize("key,choices", [
    ("coordinates", COORDINATES), ("solver", SOLVERS), ("constraint_strategy", STRATEGIES),
    ("fit_loss", LOSSES), ("sequence_format", SEQUENCE_FORMATS),
    ("cage_reference", REFERENCES)])
def test_schema_choices_are_the_library_choices(key, choices):
    assert sorted(settings.schema()["properties"][key]["enum"]) == sorted(choices)


@pytest.mark.parametrize("stage,dest,key", STAGE_ARGUMENTS)
def test_stage_defaults_are_the_schema_defaults(stage, dest, key):
    parser = stage_parser(stage)
    assert parser.get_default(dest) == settings.default(key)
    action = next(a for a in parser._actions if a.dest == dest)
    if action.choices is not None:
        assert sorted(action.choices) == sorted(settings.schema()["properties"][key]["enum"])


def test_every_setting_reaches_the_workflow():
    """Every key is read by the workflow (rules/*.smk), so none is dead."""
    text = "".join(p.read_text() for p in (REPO / "rules").glob("*.smk"))
    for key in settings.defaults():
        assert f'config["{key}"]' in text, key


def test_booleans_from_the_command_line_are_read_as_booleans():
    config = {**settings.defaults(), "fit_rotations": "false", "track_velocity": "True"}
    settings.check_config(config)
    assert config["fit_rotations"] is False and config["track_velocity"] is True
