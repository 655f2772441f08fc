"""``live_figure``: one figure, drawn once as an image, redrawn in place by its controls."""

import pytest


def test_live_figure_draws_once_and_redraws_on_every_move(capsys):
    import ipywidgets as w

    from iida_lite.style import live_figure

    calls = []

    def draw(fig, x=1.0):
        calls.append(x)
        fig.subplots().plot([0, 1], [0, x])
        return f"x = {x:.2f}"

    slider = w.FloatSlider(value=0.5, min=0, max=1, step=0.25)
    box = live_figure(draw, {"x": slider}, figsize=(3, 2))
    assert box is not None and slider in box.children[0].children
    assert calls == [0.5]
    slider.value = 0.75
    assert calls == [0.5, 0.75]
    assert "x = 0.75" in capsys.readouterr().out  # the printed line follows the control


def test_live_figure_without_controls_is_one_static_figure(capsys):
    from iida_lite.style import live_figure

    assert live_figure(lambda fig: fig.subplots() and "static", None, figsize=(3, 2)) is None
    assert "static" in capsys.readouterr().out


def test_a_redraw_that_raises_says_so_and_reraises(capsys):
    import ipywidgets as w

    from iida_lite.style import live_figure

    def draw(fig, x=0):
        if x:
            raise ZeroDivisionError("on purpose")
        fig.subplots()
        return "fine"

    slider = w.IntSlider(value=0)
    live_figure(draw, {"x": slider}, figsize=(3, 2))
    with pytest.raises(ZeroDivisionError):
        slider.value = 1
    assert "redraw failed: ZeroDivisionError: on purpose" in capsys.readouterr().out


@pytest.mark.parametrize("lo, hi, expect", [
    (3e-3, 2e-2, ["0.005", "0.01", "0.02"]),  # under a decade: 1-2-5
    (3e-3, 5e-3, ["0.003", "0.004", "0.005"]),  # a fraction of one: every integer multiple
    (1e-4, 1e2, ["0.0001", "0.001", "0.01", "0.1", "1", "10", "100"]),  # wide: decades only
])
def test_a_short_log_axis_gets_more_than_one_number(lo, hi, expect):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from iida_lite.course import readable_log_axis

    fig, ax = plt.subplots()
    ax.plot([lo, hi], [1, 2])
    ax.set_xscale("log")
    fig.canvas.draw()
    before = [t.get_text() for t in ax.get_xticklabels() if lo <= t.get_position()[0] <= hi]
    limits = ax.get_xlim()
    readable_log_axis(ax)
    fig.canvas.draw()
    shown = [t.get_text() for t in ax.get_xticklabels()
             if lo * 0.999 <= t.get_position()[0] <= hi * 1.001 and t.get_text()]
    assert shown == expect and ax.get_xlim() == limits
    if hi / lo < 10:
        assert len([t for t in before if t]) < 2  # what matplotlib alone would label
    with pytest.raises(ValueError, match="not 'log'"):
        readable_log_axis(ax, "y")
    plt.close(fig)
