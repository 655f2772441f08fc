"""Experiments: the scale tables, Table I, the latent and open-loop studies, their results
files, and the paper's own numbers (``paper``) printed beside ours."""

from __future__ import annotations

from iida_lite.experiments import paper  # noqa: I001  (the paper's numbers, a module)
from iida_lite.experiments.ceiling_study import (
    ceiling_lines,
    load_ceiling,
    plot_ceiling,
    run_ceiling_study,
    shipped_ceiling,
)
from iida_lite.experiments.coverage import coverage_lines, coverage_summary, plot_coverage
from iida_lite.experiments.floors_study import shipped_floors
from iida_lite.experiments.k_sweep import (
    k_lines,
    load_k_sweep,
    plot_k_sweep,
    run_k_sweep,
    shipped_k_sweep,
)
from iida_lite.experiments.latent_study import (
    LatentStudyConfig,
    load_study,
    plot_study,
    render_study,
    run_study,
    study_verdicts,
    train_test_grid,
)
from iida_lite.experiments.noise_facts import load_noise_facts, render_noise_facts
from iida_lite.experiments.open_loop_study import load_open_loop, run_open_loop_study
from iida_lite.experiments.results import (
    best_reduction,
    block_key,
    block_verdict,
    describe_change,
    in_method_order,
    interval_sentence,
    load_results,
    merge_results,
    outlier_lines,
    outlier_seeds,
    paired_interval,
    plot_table,
    render_details,
    render_table,
    seed_verdict,
    shipped_files,
    shipped_results,
    summarize,
    variant_label,
)
from iida_lite.experiments.results_file import load_any
from iida_lite.experiments.robot_latent import (
    RobotLatentConfig,
    load_robot_latent,
    plot_robot_latent,
    run_robot_latent,
)
from iida_lite.experiments.scales import SCALES, ExperimentConfig
from iida_lite.experiments.stops_study import load_stops
from iida_lite.experiments.table1 import (
    render_robot_errors,
    rms_euclidean_m,
    robot_errors,
    run_experiment,
)
from iida_lite.experiments.table2 import (
    TableIIConfig,
    load_table2,
    prepare_objects,
    run_table2,
    shipped_table2,
)
from iida_lite.experiments.table2_render import render_table2
from iida_lite.experiments.table2_stats import context_sweep, per_object_table, summarize_table2
from iida_lite.paths import results_dir
from iida_lite.robot.dataset import task_datasets

__all__ = [
    "load_any",
    "load_stops",
    "outlier_lines",
    "outlier_seeds",
    "shipped_floors",
    "coverage_lines",
    "coverage_summary",
    "plot_coverage",
    "variant_label",
    "k_lines",
    "load_k_sweep",
    "plot_k_sweep",
    "run_k_sweep",
    "shipped_k_sweep",
    "interval_sentence",
    "paired_interval",
    "ceiling_lines",
    "load_ceiling",
    "plot_ceiling",
    "run_ceiling_study",
    "shipped_ceiling",
    "RobotLatentConfig",
    "load_noise_facts",
    "render_noise_facts",
    "TableIIConfig",
    "context_sweep",
    "load_robot_latent",
    "load_table2",
    "per_object_table",
    "plot_robot_latent",
    "prepare_objects",
    "render_robot_errors",
    "render_table2",
    "rms_euclidean_m",
    "robot_errors",
    "run_robot_latent",
    "run_table2",
    "shipped_table2",
    "summarize_table2",
    "study_verdicts",
    "train_test_grid",
    "results_dir",
    "ExperimentConfig",
    "LatentStudyConfig",
    "SCALES",
    "best_reduction",
    "block_key",
    "block_verdict",
    "describe_change",
    "in_method_order",
    "load_open_loop",
    "load_results",
    "load_study",
    "merge_results",
    "paper",
    "plot_study",
    "plot_table",
    "render_study",
    "render_details",
    "render_table",
    "run_experiment",
    "run_open_loop_study",
    "run_study",
    "seed_verdict",
    "shipped_files",
    "shipped_results",
    "summarize",
    "task_datasets",
]
