"""One-off migration of the shipped checkpoints (data/checkpoints) to recipe keys (issue 25).

Until this migration, load mode found a shipped checkpoint by the bytes of the data it was
trained on (their content hashes), so a reader whose MuJoCo build differed in the last bits
found nothing and trained on the spot. This script records, for every manifest entry, the
recipe of its data (``train.cached.shipped_recipe``) and its MSE on a compact evaluation set
shipped beside it (``train.cached.evaluation_set``), then renames the file after its recipe.

It simulates the candidate datasets (seed 0: the paper's Slide Puck data, Push Box's paper-scale
validation split, the robot log's splits and the bodies' CPU-scale data) and assigns each entry
the datasets whose content hashes equal the ones it recorded, so a recipe is attached only
where the data are proven to be the ones it was trained on (Push Box: its validation split; its
training split takes 20 minutes to simulate and comes from the same configuration). An entry
whose data no longer match is left out and reported: rebuild it with its ``command``.

    IIDA_CACHE=/tmp/migrate python scripts/migrate_checkpoints_recipes.py
"""

from __future__ import annotations

import dataclasses
import json
import sys

from iida_lite.data import DatasetConfig
from iida_lite.data.context import ContextDataset, ContextSampling
from iida_lite.experiments.table1 import task_datasets
from iida_lite.io import sha256_file, update_json
from iida_lite.modes import checkpoint_dir
from iida_lite.train.cached import (
    EVAL_SEED,
    MANIFEST,
    _eval_path,
    eval_mse,
    evaluation_set,
    key_fields,
    manifest,
    recipe_key,
    shipped_recipe,
)
from iida_lite.train.checkpoints import load_model
from iida_lite.train.loop import TrainConfig


def candidates() -> dict[str, ContextDataset]:
    """``{content hash: dataset}`` of every dataset a shipped checkpoint may come from."""
    out = {}
    sets = [task_datasets("slide_puck", "cpu", 0, progress=False),
            task_datasets("push_box", "cpu", 0, progress=False, splits=("val",)),
            task_datasets("robot_slide", "cpu", 0, progress=False)]
    sets += [task_datasets(body, "cpu", 0, progress=False)
             for body in ("hopper", "swimmer", "humanoid")]
    for data in sets:
        for ds in data.values():
            out[ds.content_hash()] = ds
    return out


def train_config(fields: dict) -> TrainConfig:
    """The ``TrainConfig`` a manifest entry's ``config`` records."""
    fields = dict(fields)
    fields["sampling"] = ContextSampling(**fields["sampling"])
    for name in ("n_context_range",):
        if isinstance(fields.get(name), list):
            fields[name] = tuple(fields[name])
    known = {f.name for f in dataclasses.fields(TrainConfig)}
    return TrainConfig(**{k: v for k, v in fields.items() if k in known})


def main() -> int:
    folder = checkpoint_dir()
    doc = manifest(folder)
    built_with = doc.get("versions", {})
    by_hash = candidates()
    push_box_train = DatasetConfig.paper("push_box").recipe("train")
    new_models: dict[str, dict] = {}
    renames: list[tuple[str, str]] = []
    left_out = []
    for name, entry in sorted(doc["models"].items()):
        train_hash, val_hash = entry["data"]
        val = by_hash.get(val_hash)
        train = by_hash.get(train_hash)
        if val is None or (train is None and entry["family"] != "push_box"):
            left_out.append(name)
            print(f"{name}: its data no longer match ({entry['family']}): rebuild it with "
                  f"`{entry['command']}`")
            continue
        train_recipe = train.recipe if train is not None else push_box_train
        config = train_config(entry["config"])
        if key_fields(config, "cpu") != entry["config"]:
            raise SystemExit(f"{name}: its training config does not round-trip: "
                             f"{key_fields(config, 'cpu')} != {entry['config']}")
        recipe = shipped_recipe(entry["method"], train_recipe, val, config, entry["seed"],
                                entry["overrides"])
        new_name = f"{entry['method']}-{recipe_key(recipe)}.pt"
        eval_set = evaluation_set(val)
        eval_file = _eval_path(folder, val)
        if not eval_file.exists():
            eval_set.save(eval_file)
        model = load_model(folder / name, device="cpu")
        n = entry["n_context"]
        new_models[new_name] = {
            **entry, "recipe": recipe,
            "eval": {"file": eval_file.relative_to(folder).as_posix(),
                     "sha256": sha256_file(eval_file), "n_context": n, "seed": EVAL_SEED,
                     "transitions": eval_set.n_transitions,
                     "mse": eval_mse(model, ContextDataset.load(eval_file), n)},
            "versions": entry.get("versions", built_with)}
        renames.append((name, new_name))
        print(f"{name} -> {new_name}: eval MSE {new_models[new_name]['eval']['mse']:.6e} on "
              f"{eval_set.n_transitions} transitions")
    for old, new in renames:
        (folder / old).rename(folder / new)

    def change(old: dict) -> dict:
        old["models"] = new_models
        return old

    update_json(folder / MANIFEST, change)
    for name in left_out:
        (folder / name).unlink()
    print(json.dumps({"migrated": len(renames), "left_out": left_out}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
