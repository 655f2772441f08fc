"""The one results-file type: header, versions, locked updates, compact record tables."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from iida_lite.experiments.results_file import KINDS, ResultsFileError, ResultsKind, load_any
from iida_lite.experiments.table2 import TABLE2, load_table2, shipped_table2


def _derive(rec, config):
    return {"double": 2.0 * rec["x"]}


KIND = ResultsKind("iida-lite-test-records", 2, "test study", accepts=(1,),
                   records="trials", derive=_derive)


def _doc(n=5):
    rng = np.random.default_rng(0)
    blocks = {}
    for b in ("a/0/4", "b/0/4"):
        trials = [{"name": f"obj{i % 3}" + ("-long" * (b == "b/0/4")), "i": i,
                   "x": float(rng.normal()), "end": [float(v) for v in rng.normal(size=2)],
                   "pred": [math.nan, math.nan], "ok": bool(i % 2)} for i in range(n)]
        for t in trials:
            t["double"] = 2.0 * t["x"]
        blocks[b] = {"trials": trials, "val_mse": 0.5}
    return KIND.new("test", {"judge": "true"}, blocks=blocks)


def test_records_round_trip_bit_for_bit_and_derived_fields_are_not_stored(tmp_path):
    path = tmp_path / "r.json"
    doc = _doc()
    KIND.save(path, doc)
    back = KIND.load(path)
    assert json.dumps(back["blocks"], sort_keys=True) == json.dumps(doc["blocks"],
                                                                    sort_keys=True)
    stored = json.loads(path.read_text())["blocks"]["a/0/4"]
    assert "trials" not in stored and stored["n_records"] == 5
    assert "double" not in stored["stored_fields"] and "double" in stored["record_fields"]
    with np.load(KIND.table_path(path)) as z:
        assert "c_double" not in z.files and z["c_x"].dtype == np.float64


def test_a_derived_field_that_does_not_come_back_exactly_is_stored(tmp_path):
    path = tmp_path / "r.json"
    doc = _doc()
    doc["blocks"]["a/0/4"]["trials"][2]["double"] = 1.0 + 2.0 ** -40  # not 2 x
    KIND.save(path, doc)
    assert "double" in json.loads(path.read_text())["blocks"]["a/0/4"]["stored_fields"]
    assert "double" not in json.loads(path.read_text())["blocks"]["b/0/4"]["stored_fields"]
    assert KIND.load(path)["blocks"]["a/0/4"]["trials"][2]["double"] == 1.0 + 2.0 ** -40


def test_a_changed_missing_or_foreign_table_is_refused(tmp_path):
    path = tmp_path / "r.json"
    KIND.save(path, _doc())
    table = KIND.table_path(path)
    with np.load(table) as z:
        cols = {k: z[k] for k in z.files}
    cols["c_x"][1] += 1e-12  # one value of block a, one ulp or so
    np.savez_compressed(table, **cols)
    with pytest.raises(ResultsFileError, match=r"block 'a/0/4' .* SHA-256 differs"):
        KIND.load(path)
    table.unlink()
    with pytest.raises(ResultsFileError, match="does not exist; copy the two files together"):
        KIND.load(path)
    table.write_bytes(b"not an npz")
    with pytest.raises(ResultsFileError, match="not a readable test study table"):
        KIND.load(path)


def test_a_crash_between_the_two_writes_leaves_a_readable_pair(tmp_path):
    """The table is written first: a table with a block the JSON does not name yet (the
    writer died before its JSON) reads as the JSON's blocks."""
    path = tmp_path / "r.json"
    doc = _doc()
    one = {**doc, "blocks": {"a/0/4": doc["blocks"]["a/0/4"]}}
    KIND.save(path, one)
    json_before = path.read_bytes()
    KIND.save(path, doc)
    path.write_bytes(json_before)  # as if the second JSON write never happened
    back = KIND.load(path)
    assert list(back["blocks"]) == ["a/0/4"]
    assert back["blocks"]["a/0/4"]["trials"] == KIND.load(path)["blocks"]["a/0/4"]["trials"]


def test_format_and_version_are_checked_and_update_keeps_every_writer(tmp_path):
    path = tmp_path / "r.json"
    path.write_text(json.dumps({"format": "iida-lite-other", "version": 2}))
    with pytest.raises(ResultsFileError, match="is not an iida-lite test study file"):
        KIND.load(path)
    path.write_text(json.dumps({"format": KIND.format, "version": 7}))
    with pytest.raises(ResultsFileError, match=r"has test study version 7; .* \[1, 2\]"):
        KIND.load(path)
    path.unlink()

    def add(key):
        def change(old):
            cur = old or KIND.new("t", {}, blocks={})
            cur["blocks"][key] = _doc(2)["blocks"]["a/0/4"]
            return cur
        return change

    KIND.update(path, add("x"))
    out = KIND.update(path, add("y"))
    assert set(out["blocks"]) == {"x", "y"} and load_any(path)["blocks"] == out["blocks"]
    with pytest.raises(ValueError, match="another configuration"):
        KIND.resume(path, {"other": 1})


def test_every_study_registers_one_kind_and_table2_files_are_small():
    import iida_lite.experiments  # noqa: F401  (registers every kind)
    for fmt in ("iida-lite-results", "iida-lite-table2", "iida-lite-latent-study",
                "iida-lite-robot-latent", "iida-lite-noise-facts", "iida-lite-ceiling",
                "iida-lite-ksweep", "iida-lite-open-loop", "iida-lite-floors",
                "iida-lite-stops"):
        assert fmt in KINDS, fmt
    assert KINDS["iida-lite-table2"] is TABLE2
    for path, _ in shipped_table2():
        assert path.stat().st_size + TABLE2.table_path(path).stat().st_size < 600_000
        res = load_table2(path)
        assert res["version"] == TABLE2.version
        assert sum(len(b["trials"]) for b in res["blocks"].values()) > 1000


def test_nan_and_signed_zero_come_back_as_they_were(tmp_path):
    path = tmp_path / "r.json"
    doc = _doc(3)
    trial = doc["blocks"]["a/0/4"]["trials"][0]
    trial["x"] = -0.0
    trial["double"] = -0.0  # 2 x -0.0 is -0.0: derived, and its sign kept
    doc["blocks"]["a/0/4"]["trials"][1]["x"] = math.nan
    doc["blocks"]["a/0/4"]["trials"][1]["double"] = math.nan
    KIND.save(path, doc)
    one, two = KIND.load(path), KIND.load(path)
    assert one == two  # NaNs are the json module's own, derived ones too
    back = one["blocks"]["a/0/4"]["trials"]
    assert math.copysign(1.0, back[0]["x"]) == -1.0
    assert math.copysign(1.0, back[0]["double"]) == -1.0 and math.isnan(back[1]["double"])


FACTOR = [2.0]


def _scaled(rec, config):
    return {"double": FACTOR[0] * rec["x"]}


SCALED = ResultsKind("iida-lite-test-scaled", 1, "scaled study", records="trials",
                     derive=_scaled)


def test_a_change_of_what_derives_a_field_fails_the_read(tmp_path):
    path = tmp_path / "r.json"
    SCALED.save(path, SCALED.new("t", {}, blocks=_doc(3)["blocks"]))
    assert "double" not in json.loads(path.read_text())["blocks"]["a/0/4"]["stored_fields"]
    FACTOR[0] = 3.0  # as if the success radius or the miss code changed
    try:
        with pytest.raises(ResultsFileError, match=r"recomputed fields \['double'\] .* changed"):
            SCALED.load(path)
    finally:
        FACTOR[0] = 2.0
    assert SCALED.load(path)["blocks"]["a/0/4"]["trials"][0]["double"] == 2.0 * _doc(3)[
        "blocks"]["a/0/4"]["trials"][0]["x"]


def test_a_block_whose_every_field_is_derived_keeps_its_records(tmp_path):
    only = ResultsKind("iida-lite-test-only-derived", 1, "derived study", records="trials",
                       derive=lambda rec, config: {"x": 1.0})
    path = tmp_path / "r.json"
    only.save(path, only.new("t", {}, blocks={"b": {"trials": [{"x": 1.0}, {"x": 1.0}]}}))
    assert only.load(path)["blocks"]["b"]["trials"] == [{"x": 1.0}, {"x": 1.0}]
