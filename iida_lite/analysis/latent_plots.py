"""iida_lite.analysis.latent_plots."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from iida_lite.analysis.latent import collect_latents, embed, self_consistency
from iida_lite.data.context import ContextDataset
from iida_lite.style import live_figure, variant_color, variant_label

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from iida_lite.models.dynamics import DynamicsModel

# ---------------------------------------------------------------------- plots
def plot_embedding(ax: Axes, xy: np.ndarray, colour_values: Any, label: str,
                   categorical: bool | None = None, axis_name: str = "t-SNE") -> Any:
    """Scatter a 2-D map coloured by ``colour_values`` (``(n,)``): environment ids (discrete
    colours) or a parameter (viridis + colour bar labelled ``label``, e.g. ``"mass [kg]"``)."""
    c = np.asarray(colour_values)
    if categorical is None:
        categorical = np.issubdtype(c.dtype, np.integer)
    if categorical:
        import matplotlib
        from matplotlib.colors import BoundaryNorm, ListedColormap

        groups, idx = np.unique(c, return_inverse=True)
        k = min(len(groups), 20)  # 20 distinct colours; each further 20 groups a new marker
        cmap = ListedColormap([matplotlib.colormaps["tab20"](i) for i in range(k)])
        norm = BoundaryNorm(np.arange(k + 1) - 0.5, k)
        markers = "o^sDvP*X"
        if len(groups) > k * len(markers):
            raise ValueError(f"plot_embedding draws at most {k * len(markers)} groups apart "
                             f"(20 colours x {len(markers)} markers); got {len(groups)}")
        for m in range(int(np.ceil(len(groups) / k))):
            pick = idx // k == m
            sc = ax.scatter(xy[pick, 0], xy[pick, 1], c=idx[pick] % k, cmap=cmap, norm=norm,
                            s=12, alpha=0.85, linewidths=0, marker=markers[m])
        ticks = range(0, k, max(1, k // 10))
        if len(groups) <= k:
            bar = ax.figure.colorbar(sc, ax=ax, label=f"{label} ({len(groups)})", ticks=ticks)
            bar.ax.set_yticklabels([str(groups[i]) for i in ticks])
        else:  # a tick names every group of its colour, in marker order: "0·20" = o 0, ^ 20
            bar = ax.figure.colorbar(sc, ax=ax, ticks=ticks)
            bar.set_label(f"{label} (marker {' '.join(markers[:m + 1])})", fontsize=9)
            bar.ax.set_yticklabels(["·".join(str(groups[j]) for j in range(i, len(groups), k))
                                    for i in ticks], fontsize=8)
    else:
        sc = ax.scatter(xy[:, 0], xy[:, 1], c=c.astype(float), cmap="viridis", s=12,
                        alpha=0.85, linewidths=0)
        ax.figure.colorbar(sc, ax=ax, label=label)
    ax.set(xlabel=f"{axis_name} 1 (arbitrary units)", ylabel=f"{axis_name} 2 (arbitrary units)")
    return sc


def plot_sweep(ax: Axes, curves: Mapping[str, Any], sizes: Sequence[int],
               ylabel: str = "test MSE (m²)", scale: float = 1.0,
               chance: float | None = None, title: str | None = None) -> None:
    """One line per model of a quantity against the context size ``N`` (symlog x axis, so
    ``N = 0`` shows); ``scale`` divides the values; ``chance`` draws a dashed chance line."""
    for name, values in curves.items():
        ax.plot(list(sizes), np.asarray(values, dtype=float) / scale, "o-" if " " not in name
                else "s--", color=variant_color(name), label=variant_label(name))
    if chance is not None:
        ax.axhline(chance, color="0.4", ls="--", lw=1, label=f"chance ({chance:.3f})")
    ax.set_xscale("symlog", base=2, linthresh=1)
    ax.set_xticks(list(sizes), [str(n) for n in sizes])
    ax.set(xlabel="context size N (points)", ylabel=ylabel)
    if title:
        ax.set_title(title)
    ax.legend(fontsize=8)


def plot_probe(ax: Axes, scores: Mapping[str, Mapping[Any, float]],
               floor: Mapping[str, Mapping[Any, float]] | None = None,
               scored_on: str = "held-out environments") -> None:
    """Bars of probe R^2 per parameter (one group per parameter, one bar per encoder); the
    floor of each encoder (``{encoder: {parameter: R^2}}``, random init) as black ticks.
    ``scored_on`` names the environments the R^2 was scored on (the y label), so the label
    says what the caller's title says."""
    names = list(next(iter(scores.values())))
    x = np.arange(len(names))
    width = 0.8 / len(scores)
    for k, (enc, r2) in enumerate(scores.items()):
        pos = x + (k - (len(scores) - 1) / 2) * width
        ax.bar(pos, [r2[n] for n in names], width, color=variant_color(enc),
               label=variant_label(enc))
        if floor is not None and enc in floor:
            ax.scatter(pos, [floor[enc][n] for n in names], marker="_", s=120, color="k",
                       zorder=3, label="random-init encoder (floor)" if k == 0 else None)
    ax.axhline(0, color="0.3", lw=0.8)
    ax.set_xticks(x, [str(n) for n in names], rotation=35, ha="right")
    ax.set(ylabel=f"R² on {scored_on} (-)", ylim=(max(-1.0, ax.get_ylim()[0]), 1.0))
    ax.legend(fontsize=8)


# ---------------------------------------------------------------------- explorer
def draw_explorer(fig: Any, model: DynamicsModel, dataset: ContextDataset, n_context: int,
                  env: int = 0, n_envs: int = 10, n_sets: int = 10, seed: int = 0,
                  title: str = "") -> None:
    """Two panels on ``fig``: the PCA latent map of ``n_envs`` environments at context size
    ``n_context`` (``env`` highlighted) and one prediction of ``env``'s first transition."""
    fig.clear()
    ax_map, ax_pred = fig.subplots(1, 2)
    envs = np.unique(np.r_[np.arange(min(n_envs, dataset.n_envs)), env])
    n = min(n_context, int(dataset.env_counts()[envs].min()) - 1)
    z, lab = collect_latents(model, dataset, n, n_sets, envs, seed)
    xy = embed(z, "pca", seed) if np.ptp(z, axis=0).max() > 1e-9 else np.zeros((len(z), 2))
    plot_embedding(ax_map, xy, lab, "environment", axis_name="PCA")
    ax_map.scatter(*xy[lab == env].T, s=60, facecolors="none", edgecolors="k",
                   label=f"env {env}")
    ax_map.set_title(f"{variant_label(title)}: latents at N={n}, SC={self_consistency(z, lab):.2f}",
                     fontsize=10)
    query = np.flatnonzero(dataset.env_ids == env)[:1]
    batch = dataset.make_batch(query, n, np.random.default_rng(seed), str(model.device))
    s = batch.s[0].cpu().numpy()[:2]
    true_d = (batch.s_next[0].cpu().numpy()[:2] - s) * 100  # cm
    pred_d = (model.predict(batch)[0].cpu().numpy()[:2] - s) * 100
    off = dataset.state_dim + dataset.action_dim  # s' starts after [s, a]
    for p in batch.context[0].cpu().numpy():  # what the context showed: its displacements
        ax_pred.annotate("", (p[off:off + 2] - p[:2]) * 100, (0, 0),
                         arrowprops={"arrowstyle": "->", "color": "0.75"})
    ax_pred.plot([0, true_d[0]], [0, true_d[1]], "k-", lw=2, label="true")
    ax_pred.plot([0, pred_d[0]], [0, pred_d[1]], "--", color=variant_color(model.name) or "C0",
                 lw=2, label=f"predicted (N={n})")
    ax_pred.plot([], [], color="0.75", label="context pushes")
    names = [nm.split(" [")[0] for nm in dataset.meta.get("state_names") or ["x", "y"]]
    lim = 1.1 * max(1e-3, np.abs(np.r_[true_d, pred_d]).max(),
                    *[np.abs((p[off:off + 2] - p[:2]) * 100).max()
                      for p in batch.context[0].cpu().numpy()])
    ax_pred.set(xlim=(-lim, lim), ylim=(-lim, lim), aspect="equal",
                xlabel=f"displacement {names[0]} (cm)", ylabel=f"displacement {names[1]} (cm)",
                title=f"env {env}, one slide: error {np.linalg.norm(pred_d - true_d):.1f} cm")
    ax_pred.legend(fontsize=7)


def latent_explorer(models: Mapping[str, Mapping[str, DynamicsModel]],
                    datasets: Mapping[str, ContextDataset], n_context: int = 8,
                    interactive: bool | None = None) -> Any:
    """Explore latents: choose the encoder, context size ``N`` and environment (and the task,
    when there are several).

    Args:
        models: ``{task: {encoder name: IIDA model}}``.
        datasets: ``{task: ContextDataset}`` (test environments) with the same keys.
        n_context: the default ``N``.
        interactive: add ipywidgets controls (default: when ipywidgets can be imported).

    Draws one figure for the first task and encoder with a line of text under it (works
    anywhere, also without a browser); with controls, that same figure and line are redrawn in
    place (``iida_lite.style.live_figure``). Returns the box of controls, or the static figure.
    """
    import matplotlib.pyplot as plt

    if not models or set(models) - set(datasets):
        raise ValueError(f"models and datasets need the same tasks; got {sorted(models)} and "
                         f"{sorted(datasets)}")
    first = next(iter(models))
    figsize = (9.5, 4.0)  # fits a ~1000 px notebook column unscaled
    if interactive is False:
        fig = plt.figure(figsize=figsize)
        enc = next(iter(models[first]))
        draw_explorer(fig, models[first][enc], datasets[first], n_context, title=enc)
        plt.show()
        return fig

    def draw(fig: Any, task: str = first, encoder: str | None = None, N: int = n_context,
             env: int = 0) -> str:
        encoder = encoder or next(iter(models[task]))
        draw_explorer(fig, models[task][encoder], datasets[task], N, env, title=encoder)
        n = min(N, int(datasets[task].env_counts().min()) - 1)
        return f"task {task}, encoder {encoder}, N = {n}, env {env}"

    try:
        import ipywidgets as w
    except ImportError:
        return live_figure(draw, None, figsize)
    most = max(int(d.env_counts().min()) - 1 for d in datasets.values())
    wide = {"style": {"description_width": "initial"}}
    controls = {
        "task": w.Dropdown(options=list(models), value=first, description="task", **wide),
        "encoder": w.Dropdown(options=list(models[first]), description="encoder", **wide),
        "N": w.IntSlider(value=n_context, min=0, max=most, description="N", **wide),
        "env": w.IntSlider(value=0, min=0, max=datasets[first].n_envs - 1, description="env",
                           **wide),
    }
    t, e, env = controls["task"], controls["encoder"], controls["env"]

    def new_task(_: Any) -> None:  # observed before the redraw: the options follow the task
        with e.hold_trait_notifications(), env.hold_trait_notifications():
            e.options = list(models[t.value])
            env.value = min(env.value, datasets[t.value].n_envs - 1)
            env.max = datasets[t.value].n_envs - 1

    t.observe(new_task, names="value")
    if len(models) == 1:  # a dropdown with a single option is no choice: leave it out
        del controls["task"]
    rows = [[k for k in ("task", "encoder") if k in controls], ["N", "env"]]
    return live_figure(draw, controls, figsize, rows=rows)
