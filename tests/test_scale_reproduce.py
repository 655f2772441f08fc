"""``python -m iida_lite reproduce`` (issue 20): one small table end to end, its manifest, and a
rerun that is a cache hit."""

from __future__ import annotations

import json
import os
import time

import pytest

from iida_lite.__main__ import main
from iida_lite.experiments.reproduce import TABLE1_TASKS, products, select


def test_products_cover_every_table_and_figure():
    names = [p.name for p in products("smoke")]
    assert names[:len(TABLE1_TASKS)] == [f"table1-{t}" for t in TABLE1_TASKS]
    for name in ("latent-slide_puck", "latent-push_box", "openloop-hopper", "openloop-swimmer",
                 "openloop-humanoid", "table2", "robot-latent"):
        assert name in names
    assert select(products("smoke"), ["openloop"]) == [f"openloop-{b}" for b in
                                                       ("hopper", "swimmer", "humanoid")]
    with pytest.raises(ValueError, match="names no product"):
        select(products("smoke"), ["table3"])


def test_reproduce_one_small_table(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("IIDA_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "repro"
    argv = ["reproduce", "--scale", "smoke", "--only", "table1-robot_slide", "--seeds", "0",
            "--methods", "dr", "iida-mean", "--steps", "60", "--device", "cpu",
            "--out", str(out)]
    t0 = time.perf_counter()
    assert main(argv) == 0
    assert time.perf_counter() - t0 < 60
    printed = capsys.readouterr().out
    assert "| Robot (simulated arm) (1e-3), ours, smoke scale, 1 seed |" in printed
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["format"] == "iida-lite-reproduce-manifest"
    entries = manifest["products"]
    assert list(entries) == [p.name for p in products("smoke")]
    first = entries["table1-robot_slide"]
    assert first["status"] == "ran" and first["models_trained"] == 2
    assert (first["runs_before"], first["runs_after"]) == (None, 2)
    assert first["wall_s"] > 0
    assert (out / "table1-robot_slide-smoke.json").exists()
    # provenance: the product's file records its own command (the one that remakes it alone),
    # the manifest keeps it beside the reproduce command itself
    made = json.loads((out / "table1-robot_slide-smoke.json").read_text())["command"]
    assert made == first["command"] and made.startswith("python -m iida_lite table1 ")
    assert manifest["command"] == "python -m iida_lite reproduce " + " ".join(argv[1:])
    assert {e["status"] for k, e in entries.items() if k != "table1-robot_slide"} == {
        "not selected"}
    # resumable: a second call finds everything done and trains nothing
    assert main(argv) == 0
    again = json.loads((out / "manifest.json").read_text())["products"]["table1-robot_slide"]
    assert again["status"] == "cache hit" and again["models_trained"] == 0
    assert (again["runs_before"], again["runs_after"]) == (2, 2)


def test_models_trained_counts_this_products_models_only(tmp_path, monkeypatch):
    """Another writer adding models to the same cache while a product runs (a notebook, a
    second reproduce) is not counted as the product's."""
    from iida_lite.experiments import reproduce as rep
    from iida_lite.modes import RUN_TAG_ENV, run_tag
    from iida_lite.train.cached import log_trained, trained_under

    monkeypatch.setenv("IIDA_CACHE", str(tmp_path / "cache"))
    monkeypatch.delenv(RUN_TAG_ENV, raising=False)
    models = tmp_path / "cache" / "models"
    models.mkdir(parents=True)

    def run(argv):
        (models / "someone-elses.pt").write_bytes(b"x")  # another writer, no tag
        with run_tag("another-reproduce"):  # and one logging under its own tag
            log_trained(models / "another-reproduces.pt")
        return main(argv)

    manifest = rep.reproduce("smoke", tmp_path / "repro", only=["table1-robot_slide"],
                             seeds=(0,), methods=("dr",), steps=30, device="cpu", run=run,
                             quiet=True)
    entry = manifest["products"]["table1-robot_slide"]
    assert entry["status"] == "ran" and entry["models_trained"] == 1
    assert len(list(models.glob("*.pt"))) == 2  # its model and the other writer's
    assert trained_under("another-reproduce") == ["another-reproduces.pt"]
    assert RUN_TAG_ENV not in os.environ  # the tag is put back as it was


def test_the_ledger_keeps_tags_apart_and_survives_a_torn_line(tmp_path, monkeypatch):
    from pathlib import Path

    from iida_lite.modes import RUN_TAG_ENV, run_tag
    from iida_lite.train.cached import LEDGER, log_trained, trained_under

    monkeypatch.setenv("IIDA_CACHE", str(tmp_path / "cache"))
    monkeypatch.delenv(RUN_TAG_ENV, raising=False)
    log_trained(Path("untagged.pt"))  # no tag set: nothing written
    assert not (tmp_path / "cache" / LEDGER).exists()
    with run_tag("a"):
        log_trained(Path("one.pt"))
        with run_tag("b"):
            log_trained(Path("two.pt"))
        log_trained(Path("three.pt"))
    with (tmp_path / "cache" / LEDGER).open("a") as fh:
        fh.write('{"model": "torn.pt", "ta')  # a writer killed mid-line
    assert trained_under("a") == ["one.pt", "three.pt"]
    assert trained_under("b") == ["two.pt"]
    with pytest.raises(RuntimeError), run_tag("c"):
        raise RuntimeError("a product that fails")
    assert RUN_TAG_ENV not in os.environ  # put back as it was, also after a failure


def test_reproduce_records_a_failed_product(tmp_path, monkeypatch):
    monkeypatch.setenv("IIDA_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "repro"
    # an unknown method: table1 refuses (exit code 2), reproduce records it and goes on
    code = main(["reproduce", "--scale", "smoke", "--only", "table1-robot_slide", "--seeds",
                 "0", "--methods", "bogus-method", "--out", str(out)])
    assert code == 1
    entry = json.loads((out / "manifest.json").read_text())["products"]["table1-robot_slide"]
    assert entry["status"] == "failed" and "exit code 2" in entry["error"]
