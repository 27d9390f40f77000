"""io.yamlio: the documents and the errors of yaml.safe_load, through libyaml."""

import pytest
import yaml

from cagetrack.io.schemas import SCHEMA_DIR
from cagetrack.io.yamlio import load_yaml


def test_the_same_documents_as_safe_load():
    for path in sorted(SCHEMA_DIR.glob("*.yaml")):
        text = path.read_text(encoding="utf-8")
        with open(path, encoding="utf-8") as fh:
            assert load_yaml(fh) == load_yaml(text) == yaml.safe_load(text), path.name


@pytest.mark.parametrize("text", ["name: [unclosed\n", "!!python/object/apply:os.system [ls]\n",
                                  "a: 1\n b: 2\n", "a: *missing\n"])
def test_the_same_errors_as_safe_load(tmp_path, text):
    # libyaml words some errors otherwise: a document it refuses is read again.
    path = tmp_path / "doc.yaml"
    path.write_text(text, encoding="utf-8")

    def message(load, from_file):
        with pytest.raises(yaml.YAMLError) as error:
            if from_file:
                with open(path, encoding="utf-8") as fh:
                    load(fh)
            else:
                load(text)
        return str(error.value)

    for from_file in (False, True):
        assert message(load_yaml, from_file) == message(yaml.safe_load, from_file)
