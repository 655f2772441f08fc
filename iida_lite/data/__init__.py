"""Data: environment samples, context datasets, relabelling and behaviour policies (paper §III, §V).

``ContextDataset`` holds transitions ``(s, a, s')`` grouped by environment and samples context
sets; ``build_datasets`` simulates the single-step tasks, ``build_multistep`` collects paths
with a behaviour policy and relabels them under every environment of a split.
"""

from __future__ import annotations

from iida_lite.data.context import (
    DEFAULT_SAMPLING,
    ContextBatch,
    ContextDataset,
    ContextSampling,
    draw_n_context,
)
from iida_lite.data.multi_step import MultiStepConfig, build_multistep
from iida_lite.data.policies import (
    LinearPolicy,
    MLPPolicy,
    Paths,
    collect_paths,
    coverage,
    load_policy,
    policy_path,
)
from iida_lite.data.relabel import (
    SimulatorResetError,
    random_transitions,
    relabel,
    relabel_loop,
)
from iida_lite.data.ribbons import SPLITS, RibbonSplit, make_ribbon_split, split_index
from iida_lite.data.single_step import DatasetConfig, build_datasets

__all__ = [
    "SimulatorResetError",
    "DEFAULT_SAMPLING",
    "ContextSampling",
    "ContextBatch",
    "ContextDataset",
    "DatasetConfig",
    "LinearPolicy",
    "MLPPolicy",
    "MultiStepConfig",
    "Paths",
    "RibbonSplit",
    "SPLITS",
    "build_datasets",
    "build_multistep",
    "collect_paths",
    "coverage",
    "draw_n_context",
    "load_policy",
    "policy_path",
    "make_ribbon_split",
    "random_transitions",
    "relabel",
    "relabel_loop",
    "split_index",
]
