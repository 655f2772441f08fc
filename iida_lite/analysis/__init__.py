"""Analysis of trained models (never trains): latent self-consistency, sweeps, embeddings and
probes (paper §V-C, §V-D), context-free floors, and open-loop multi-step error."""

from __future__ import annotations

from iida_lite.analysis.floors import (
    context_free_floor,
    extrapolation,
    floor_comparison,
    spread_floor,
)
from iida_lite.analysis.latent import (
    DEFAULT_SIZES,
    chance_level,
    collect_latents,
    context_size_sweep,
    embed,
    linear_probe,
    neighbour_success,
    param_labels,
    probe_encoder,
    probe_verdicts,
    random_init_like,
    sc_verdicts,
    self_consistency,
    sweep_verdicts,
)
from iida_lite.analysis.latent_plots import (
    draw_explorer,
    latent_explorer,
    plot_embedding,
    plot_probe,
    plot_sweep,
)
from iida_lite.analysis.open_loop import open_loop_error, plot_open_loop, true_rollouts

__all__ = [
    "extrapolation",
    "DEFAULT_SIZES",
    "chance_level",
    "collect_latents",
    "context_free_floor",
    "context_size_sweep",
    "draw_explorer",
    "embed",
    "floor_comparison",
    "latent_explorer",
    "linear_probe",
    "neighbour_success",
    "open_loop_error",
    "param_labels",
    "plot_embedding",
    "plot_open_loop",
    "plot_probe",
    "plot_sweep",
    "probe_encoder",
    "probe_verdicts",
    "random_init_like",
    "sc_verdicts",
    "self_consistency",
    "sweep_verdicts",
    "spread_floor",
    "true_rollouts",
]
