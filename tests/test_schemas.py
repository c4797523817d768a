"""Every loader of a user file, fuzzed: a clear one-line input error or a valid object,
never a traceback, never a write."""

import json
import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from marta.config import TrainConfig, resolve
from marta.errors import MartaInputError
from marta.experiments import load_gains_file
from marta.gait import gait_from_dict, load_gait
from marta.schemas import CHECKPOINT, CONFIG, GAINS, GAIT, validate

JSON = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(min_value=-(2**70), max_value=2**70)
    | st.floats(allow_nan=False)
    | st.text(max_size=8),
    lambda children: (
        st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=8), children, max_size=4)
    ),
    max_leaves=20,
)
KEYS = st.sampled_from(["genome", "experiment", "format", "gains", "joint", "kp", "ki", "kd",
                        "T", "fitness_name", "controller", "waist_pitch", "trials"])  # fmt: skip
NEAR = st.dictionaries(KEYS, JSON, max_size=6)  # objects with the right field names
FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _only_input_errors(fn, value):
    try:
        fn(value)
    except MartaInputError as e:
        assert "\n" not in str(e) and str(e)


@FUZZ
@given(st.one_of(JSON, NEAR))
def test_gait_loader(value):
    _only_input_errors(gait_from_dict, value)


@FUZZ
@given(st.one_of(JSON, NEAR))
def test_gait_file(tmp_path_factory, value):
    p = tmp_path_factory.mktemp("g") / "g.json"
    p.write_text(json.dumps(value))
    _only_input_errors(load_gait, p)
    assert [f.name for f in p.parent.iterdir()] == ["g.json"]  # nothing written


@FUZZ
@given(st.one_of(JSON, NEAR))
def test_gains_file(tmp_path_factory, value):
    p = tmp_path_factory.mktemp("g") / "gains.json"
    p.write_text(json.dumps(value))
    try:
        gains = load_gains_file(p)
    except MartaInputError as e:
        assert "\n" not in str(e)
        return
    for kp, ki, kd in gains.values():  # what loads is usable
        assert all(math.isfinite(x) and 0 <= x < 1e4 for x in (kp, ki, kd))


GOOD_CONFIG = resolve("EXP-05").to_dict()


@FUZZ
@given(st.sampled_from(sorted(GOOD_CONFIG)), JSON)
def test_config_field_replaced_by_anything(key, value):
    _only_input_errors(TrainConfig.from_dict, {**GOOD_CONFIG, key: value})


@pytest.mark.parametrize("schema", [GAINS, GAIT, CONFIG, CHECKPOINT])
def test_schemas_are_valid_json_schema(schema):
    from jsonschema.validators import validator_for

    validator_for(schema).check_schema(schema)


def test_messages_name_field_and_range():
    with pytest.raises(MartaInputError, match=r"gains\.waist_pitch\.kd = -1 is outside \[0, "):
        validate({"gains": {"waist_pitch": [1, 0, -1]}}, GAINS, "gains")
    with pytest.raises(MartaInputError, match=r"population = 1 is outside \[2, 100000\]"):
        validate({**GOOD_CONFIG, "population": 1}, CONFIG, "config.json")
    with pytest.raises(MartaInputError, match="seed"):
        validate({**GOOD_CONFIG, "seed": -1}, CONFIG, "config.json")
