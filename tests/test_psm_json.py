"""io/psm_json: the one writer and reader of the wall JSON (CONTRACT.md section 2)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from psmscene.errors import InputError
from psmscene.io.psm_json import read_psm_document, read_walls, walls_to_json
from psmscene.psm.model import EndpointType, Wall
from psmscene.synth import world as synth_world


def test_synthetic_truth_and_model_share_the_schema() -> None:
    """A synth wall and a model wall through the same points write the same contract keys
    in the same order and values; the model only adds its extra keys."""
    p0, p1 = (-1.0, 2.0), (2.0, 2.0)
    truth = synth_world.Wall.build(3, [(p0, p1, "occluding", "dihedral")])
    model = Wall.through(
        3, np.array(p0), np.array(p1), EndpointType.OCCLUDING, EndpointType.DIHEDRAL
    )
    t, m = truth.to_json(), walls_to_json([model])[0]
    assert list(t) == ["id", "alpha", "d", "segments"] and list(m)[:4] == list(t)
    assert list(m)[4:] == ["cov"]
    assert (t["id"], t["alpha"], t["d"]) == pytest.approx((m["id"], m["alpha"], m["d"]))
    ts, ms = t["segments"][0], m["segments"][0]
    assert list(ms)[:4] == list(ts) == ["start", "start_type", "end", "end_type"]
    assert (ts["start_type"], ts["end_type"]) == (ms["start_type"], ms["end_type"])
    np.testing.assert_allclose([ts["start"], ts["end"]], [ms["start"], ms["end"]], atol=1e-12)


def test_read_walls_gives_the_observed_truth_walls(tmp_path: Path) -> None:
    walls = [
        synth_world.Wall.build(k, [((0.0, k), (1.0, k), "occluding", "occluding")]) for k in (0, 1)
    ]
    doc = {
        "walls": [{**w.to_json(), "observed_pixels": n} for w, n in zip(walls, (5, 0), strict=True)]
    }
    path = tmp_path / "psm.json"
    path.write_text(json.dumps(doc))
    read, observed = read_walls(path)
    assert [w.id for w in read] == [0, 1] and observed == {0}
    doc = {"walls": [w.to_json() for w in walls]}  # an interpretation.json: no counts
    path.write_text(json.dumps(doc))
    assert read_walls(path)[1] is None


@pytest.mark.parametrize(("text", "problem"), [("{", "not valid JSON"), ("[]", "no 'walls'")])
def test_a_bad_document_is_one_input_error(tmp_path: Path, text: str, problem: str) -> None:
    path = tmp_path / "psm.json"
    path.write_text(text)
    with pytest.raises(InputError, match=problem):
        read_psm_document(path)
    with pytest.raises(InputError, match="no such file"):
        read_psm_document(tmp_path / "missing.json")
