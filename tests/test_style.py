"""The figure and text style helpers (``iida_lite.style``)."""


def test_counts_take_the_plural_unless_they_are_one():
    from iida_lite.style import count

    assert count(1, "seed") == "1 seed" and count(3, "seed") == "3 seeds"
    assert count(0, "path") == "0 paths"
