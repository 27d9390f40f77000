"""One home per setting: the config schema. config.yaml, the README's table, the stages'
blocks and the library's defaults, bounds and choice lists must agree with it."""

import re
import subprocess
import sys
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest
import yaml
from snakemake.cli import parse_config
from snakemake.utils import update_config, validate

from cagetrack import settings
from cagetrack.cage import build_cage, build_sequence_cage
from cagetrack.coords import SOLVERS, tetrahedralize_cage
from cagetrack.errors import InputError
from cagetrack.export import SEQUENCE_FORMATS
from cagetrack.fit import LOSSES, STRATEGIES, FitOptions
from cagetrack.rig import COORDINATES
from cagetrack.track import KINDS, TrackOptions

REPO = Path(__file__).resolve().parent.parent
SCHEMA = REPO / "cagetrack" / "schemas" / "config.schema.yaml"


def blocks():
    """{block: its schema} of the schema's blocks."""
    return {k: s for k, s in settings.schema()["properties"].items() if "properties" in s}


def leaves():
    """{"block.key" or "key": its schema} of every setting."""
    out = {}
    for key, spec in settings.schema()["properties"].items():
        if "properties" in spec:
            out.update({f"{key}.{k}": s for k, s in spec["properties"].items()})
        else:
            out[key] = spec
    return out


def config_yaml():
    return yaml.safe_load((REPO / "config" / "config.yaml").read_text())


def test_config_yaml_is_the_schema_defaults_in_its_order():
    config, defaults = config_yaml(), settings.defaults()
    assert config == defaults
    assert list(config) == list(defaults)
    for name in blocks():
        assert list(config[name]) == list(defaults[name]), name


def test_every_setting_and_block_has_a_meaning_and_a_default():
    for key, spec in {**leaves(), **blocks()}.items():
        assert len(spec.get("description", "")) > 20, key
        assert "default" in spec, key
    for name, spec in blocks().items():
        # A block's keys are its settings alone; empty by default, filled key by key.
        assert spec["additionalProperties"] is False and spec["default"] == {}, name


def test_snakemake_validate_fills_the_defaults_of_nested_keys():
    config = {"capture": "somewhere", "track": {"samples": 10}}
    validate(config, str(SCHEMA))
    assert config == {**settings.defaults(), "capture": "somewhere",
                      "track": {**settings.block_defaults("track"), "samples": 10}}


def test_one_key_of_a_block_from_the_command_line_keeps_the_others():
    """What Snakemake does with --config: merges a block into config.yaml's, and hands the
    values inside it over as text, which check_config reads as YAML."""
    config = config_yaml()
    update_config(config, parse_config(["track={loss_factor: 2, velocity: false}",
                                        "fit={constraints_file: null}", "frames_per_job=5"]))
    assert config["track"]["loss_factor"] == "2"      # Snakemake's own reading
    settings.check_config(config)
    validate(config, str(SCHEMA))
    assert config == {**settings.defaults(), "frames_per_job": 5,
                      "track": {**settings.block_defaults("track"), "loss_factor": 2,
                                "velocity": False}}


def test_text_stays_text_where_the_schema_takes_it():
    config = {"capture": "2024", "fit": {"laplacian_weight": "auto", "constraints_file": "7"},
              "score": {"overlay_cameras": ["01", "5"]}}
    settings.check_config(config)
    assert config == {"capture": "2024", "fit": {"laplacian_weight": "auto",
                                                 "constraints_file": "7"},
                      "score": {"overlay_cameras": ["01", "5"]}}


@pytest.mark.parametrize("old,new", sorted(settings.MOVED.items()))
def test_a_moved_key_names_its_new_place(old, new):
    assert new in leaves() and old not in settings.schema()["properties"]
    with pytest.raises(InputError) as err:
        settings.check_config({**settings.defaults(), old: 2})
    assert str(err.value) == f"setting {old}: moved to {new} (see config/config.yaml)"


# Settings that came after the flat keys were retired: they had no earlier name.
ADDED_NESTED = {"report.accuracy_curve", "report.accuracy_frames"}


def test_every_setting_but_the_top_level_ones_moved_from_one_flat_key():
    assert ADDED_NESTED <= set(leaves())
    assert sorted(settings.MOVED.values()) == sorted(k for k in leaves() if "." in k
                                                     and k not in ADDED_NESTED)


@pytest.mark.parametrize("config,line", [
    ({"track": {"loss_factor": 0.5}},
     "setting track.loss_factor: got 0.5; allowed: a number > 1"),
    ({"track": {"loss_factor": "0.5"}},
     "setting track.loss_factor: got 0.5; allowed: a number > 1"),
    ({"track": {"temporal_shape": 2}},
     "setting track.temporal_shape: got 2; allowed: a number >= 0 and <= 1 or 'auto'"),
    ({"rig": {"coordinates": "barycentric"}},
     "setting rig.coordinates: got 'barycentric'; allowed: one of harmonic, mean_value"),
    ({"fit": {"laplacian_weight": "heavy"}},
     "setting fit.laplacian_weight: got 'heavy'; allowed: a number >= 0 or 'auto'"),
    ({"player": {"images": "maybe"}},
     "setting player.images: got 'maybe'; allowed: true or false"),
    ({"track": {"loss": 2}},
     "setting track.loss: unknown setting (the settings are the keys of config/config.yaml)"),
    ({"colour": "red"},
     "setting colour: unknown setting (the settings are the keys of config/config.yaml)"),
    ({"track": 2},
     "setting track: got 2; allowed: a block of settings (see config/config.yaml)"),
    ({"frames_per_job": 0}, "setting frames_per_job: got 0; allowed: an integer >= 1"),
])
def test_a_bad_setting_is_one_line_naming_its_key(config, line):
    with pytest.raises(InputError) as err:
        settings.check_config(config)
    assert str(err.value) == line


def test_the_first_bad_key_in_the_schema_order_is_named():
    with pytest.raises(InputError, match=r"^setting cage\.vertices: "):
        settings.check_config({"track": {"samples": 1}, "cage": {"vertices": 1}})


def test_readme_table_is_generated_from_the_schema():
    readme = (REPO / "README.md").read_text()
    assert settings.markdown_table() in readme, (
        "README settings table is stale: paste python -m cagetrack.settings")
    for key in leaves():
        assert f"| `{key}` |" in settings.markdown_table(), key


@pytest.mark.parametrize("key,choices", [
    ("rig.coordinates", COORDINATES), ("rig.solver", SOLVERS),
    ("fit.constraint_strategy", STRATEGIES), ("fit.loss", LOSSES),
    ("export.sequence_format", SEQUENCE_FORMATS), ("track.reconstruction", ("auto",) + KINDS)])
def test_schema_choices_are_the_library_choices(key, choices):
    assert sorted(leaves()[key]["enum"]) == sorted(choices)


def handed_blocks():
    """{stage script: block} as the rules hand them (``--settings`` of ``stage_settings``)."""
    text = "".join(p.read_text() for p in sorted((REPO / "rules").glob("*.smk")))
    out = {}
    for body in re.split(r"\n(?=rule |checkpoint )", text):
        run = re.search(r'run=stage\("(\w+)"\)', body)
        handed = re.search(r'settings=stage_settings\("(\w+)"\)', body)
        if run and handed:
            assert "--settings {params.settings}" in body, run.group(1)
            out[run.group(1)] = handed.group(1)
    return out


def test_every_setting_reaches_the_workflow():
    """Every key is read: by the rules, or by a stage the rules hand its block; and a
    stage reads the block it is handed, defaults filled (a run by hand needs none)."""
    rules = "".join(p.read_text() for p in (REPO / "rules").glob("*.smk"))
    handed = handed_blocks()
    assert set(handed.values()) == set(blocks()) - {"rebind"}   # rebind: read by the rules
    sources = {stage: (REPO / "stages" / f"{stage}.py").read_text() for stage in handed}
    # FitOptions.from_settings reads the keys of the fit block named as its fields.
    options = {f.name for f in fields(FitOptions)}
    for stage, name in handed.items():
        assert f'settings.block("{name}", args.settings)' in sources[stage], stage
        assert f'settings.add_option(parser, "{name}")' in sources[stage], stage
    for key in leaves():
        name, _, leaf = key.rpartition(".")
        if not name:
            assert f'config["{leaf}"]' in rules, key
            continue
        by_stage = any(f'["{leaf}"]' in sources[s]
                       or (leaf in options and "FitOptions.from_settings(fit)" in sources[s])
                       for s, b in handed.items() if b == name)
        assert by_stage or f'config["{name}"]["{leaf}"]' in rules, key


def test_a_stage_given_a_bad_block_stops_with_one_line(tmp_path):
    def run(text):
        return subprocess.run([sys.executable, str(REPO / "stages" / "tetrahedralize.py"),
                               "--cage", str(tmp_path / "cage.obj"), "--out",
                               str(tmp_path / "tets.h5"), "--settings", text],
                              capture_output=True, text=True)

    proc = run('{"edge_length": 0}')
    assert proc.returncode == 2
    assert proc.stderr.splitlines() == [
        "error: setting tets.edge_length: got 0; allowed: a number > 0 and <= 0.5"]
    proc = run('{"edge": 0.1}')
    assert proc.stderr.splitlines()[-1] == (
        "error: setting tets.edge: unknown setting (the settings are the keys of "
        "config/config.yaml)")
    proc = run("[1]")
    assert proc.returncode == 2 and "--settings: not a JSON object: [1]" in proc.stderr
    assert not (tmp_path / "tets.h5").exists()


def test_a_block_is_its_defaults_under_the_keys_given():
    assert settings.block("track", {}) == settings.block_defaults("track")
    assert settings.block("track", {"samples": 40}) == {**settings.block_defaults("track"),
                                                        "samples": 40}
    with pytest.raises(KeyError):
        settings.block("capture", {})


def test_options_take_their_defaults_from_the_schema():
    for options, name in ((TrackOptions(), "track"), (FitOptions(), "fit")):
        defaults = settings.block_defaults(name)
        shared = [f.name for f in fields(options) if f.name in defaults]
        assert shared, name
        for key in shared:
            if defaults[key] != "auto":     # the tracker needs a number
                assert getattr(options, key) == defaults[key], (name, key)
    # Every FitOptions field is a fit setting; every track setting but the stage's own
    # (what the reconstructions are) is a TrackOptions field.
    assert {f.name for f in fields(FitOptions)} <= set(settings.block_defaults("fit"))
    assert {f.name for f in fields(TrackOptions)} >= (set(settings.block_defaults("track"))
                                                      - {"reconstruction"})


@pytest.mark.parametrize("make,line", [
    (lambda: TrackOptions(loss_factor=1.0),
     "setting track.loss_factor: got 1.0; allowed: a number > 1"),
    (lambda: TrackOptions(samples=np.int64(3)),
     "setting track.samples: got 3; allowed: an integer >= 4 or 'auto'"),
    (lambda: TrackOptions(edge_prior=1.5),
     "setting track.edge_prior: got 1.5; allowed: a number >= 0 and <= 1"),
    (lambda: FitOptions(loss="tukey"), "setting fit.loss: got 'tukey'; allowed: one of l2, huber"),
    (lambda: FitOptions(iterations=0), "setting fit.iterations: got 0; allowed: an integer >= 1"),
    (lambda: build_cage(np.eye(4, 3), np.array([[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]]),
                        target_vertices=4),
     "setting cage.vertices: got 4; allowed: an integer >= 8"),
    (lambda: build_sequence_cage(np.eye(4, 3), np.zeros((4, 3), dtype=int), np.eye(4, 3)[None],
                                 reference="best"),
     "setting cage.reference: got 'best'; allowed: one of auto, template"),
    (lambda: tetrahedralize_cage(np.zeros((8, 3)), np.zeros((12, 3), dtype=int),
                                 refinements=4),
     "setting tets.refinements: got 4; allowed: an integer >= 0 and <= 3"),
])
def test_options_out_of_the_schemas_bounds_are_refused_in_its_words(make, line):
    with pytest.raises(InputError) as err:
        make()
    assert str(err.value) == line


def test_numpy_scalars_are_numbers_and_booleans():
    options = TrackOptions(samples=np.int64(40), velocity=np.bool_(False),
                           loss_factor=np.float32(2.0))
    assert options.samples == 40 and not options.velocity
    with pytest.raises(ValueError, match="temporal_shape must be a number, got 'auto'"):
        TrackOptions(temporal_shape="auto")
