import json

import numpy as np
import pytest

from marta.errors import MartaInputError
from marta.experiments import get_experiment
from marta.gait import GAIT_FORMAT, SHIPPED_GAIT, Gait, gait_from_dict, load_gait, save_gait

GENOME = {"T": 0.8, "D_plus": 0.0, "A_plvP": 0.0, "O_plvP": 0.12, "A_plvR": 0.0,
          "t2_plvR": 0.0, "C_knP": 0.0, "O_knP": -0.25, "t2_knP": 0.0}  # fmt: skip


def test_shipped_gait_is_self_describing():
    raw = json.loads(SHIPPED_GAIT.read_text())
    assert raw["format"] == GAIT_FORMAT
    g = load_gait()
    assert g.migrated == "" and g.label == "ROBUST-N" and g.fitness_name == "FF5"
    assert g.experiment.controller.ramp_cycles == 8
    assert g.experiment.controller.balance.swing_lift > 0.0  # it walks with its feedback
    assert "provenance" in g.meta and "validation" in g.meta


def test_round_trip(tmp_path):
    g = load_gait()
    p = save_gait(g, tmp_path / "g.json")
    h = load_gait(p)
    assert np.array_equal(h.genome, g.genome) and h.experiment == g.experiment
    assert h.to_dict() == g.to_dict()


def test_file_experiment_wins_over_the_registry(tmp_path):
    """A gait replays with the gains it was learned with, whatever the registry says."""
    exp = get_experiment("EXP-05").with_gains({"waist_pitch": (1.5, 0.25, 0.03)})
    p = save_gait(Gait(np.array(list(GENOME.values())), exp), tmp_path / "g.json")
    assert load_gait(p).experiment.controller.waist.gain("waist_pitch") == (1.5, 0.25, 0.03)


def test_old_formats_migrate(tmp_path):
    bare = gait_from_dict(GENOME)
    assert bare.label == "EXP-05" and "bare" in bare.migrated
    old = {"genome": GENOME, "experiment": "EXP-05",
           "gains": {"waist_pitch": [2.0, 0.1, 0.02]}}  # fmt: skip
    g = gait_from_dict(old)
    assert g.experiment.controller.waist.gain("waist_pitch") == (2.0, 0.1, 0.02)
    # an old best.json beside its config.json takes the run's experiment
    run = tmp_path / "run"
    run.mkdir()
    exp = get_experiment("EXP-05").with_gains({"waist_roll": (0.5, 0.0, 0.0)})
    (run / "config.json").write_text(json.dumps({"experiment": exp.to_dict()}))
    (run / "best.json").write_text(json.dumps({"genome": GENOME, "experiment": "EXP-05"}))
    assert load_gait(run).experiment == exp
    assert "config.json" in load_gait(run / "best.json").migrated


@pytest.mark.parametrize(
    "content, match",
    [
        ("[1, 2]", "JSON object"),
        ("{", "not valid JSON"),
        ('{"genome": {"T": 9}}', "genome"),
        (json.dumps({"format": "marta-gait/9", "genome": GENOME}), "format"),
        (json.dumps({"format": GAIT_FORMAT, "genome": GENOME, "experiment": "X"}), "experiment"),
        ("[" * 5000 + "]" * 5000, "JSON"),
        ('{"T": 1' + "0" * 5000 + "}", "gait|genome|JSON"),
    ],
)
def test_bad_files_are_one_line_input_errors(tmp_path, content, match):
    p = tmp_path / "g.json"
    p.write_text(content)
    with pytest.raises(MartaInputError, match=match) as e:
        load_gait(p)
    assert "\n" not in str(e.value)


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(MartaInputError, match="not found"):
        load_gait(tmp_path / "nope.json")
    with pytest.raises(MartaInputError, match="not found"):
        load_gait(tmp_path)  # a directory without best.json


def test_named_shipped_gaits():
    from marta.experiments import get_experiment
    from marta.gait import SHIPPED_GAITS

    assert load_gait("shipped").to_dict() == load_gait().to_dict()
    b = load_gait("balance")
    assert b.label == "ROBUST-B" and b.experiment == get_experiment("ROBUST-B")
    assert np.array_equal(b.genome, load_gait("robust").genome)  # the same genome, with feedback
    assert load_gait("robust").label == "ROBUST"  # the default before robust-n
    assert load_gait("robust-n").to_dict() == load_gait().to_dict()
    assert b.experiment.controller.balance.active
    assert set(SHIPPED_GAITS) == {"shipped", "robust-n", "robust", "balance", "robust-d",
                                  "from-scratch", "robust-l", "robust-m"}  # fmt: skip
    assert load_gait("robust-l").label == "ROBUST-L"
    m = load_gait("robust-m")  # recipe robust seed 2 (learned gains) + the floor feed-forward
    assert m.label == "ROBUST-M" and m.experiment.controller.balance.floor_pitch == -0.6
    assert m.meta["learned"] and "--init-genome" not in " ".join(m.meta["provenance"]["commands"])
    f = load_gait("from-scratch")  # learned from random by a recipe: no genome was given
    assert f.label == "ROBUST-D" and f.meta["provenance"]["recipe"] == "robust"
    assert "--init-genome" not in " ".join(f.meta["provenance"]["commands"])
    d = load_gait("robust-d")
    assert d.label == "ROBUST-D" and d.experiment.controller == b.experiment.controller
