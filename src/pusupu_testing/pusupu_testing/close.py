"""Summaries compared key by key, numbers to a relative tolerance."""
from __future__ import annotations


def assert_close(got, want, where: str = "", rel: float = 1e-12) -> None:
    """Equal, numbers to ``rel`` relative (absolute below magnitude 1), recursively."""
    if isinstance(want, dict):
        assert isinstance(got, dict) and set(got) == set(want), (where, got, want)
        for k in want:
            assert_close(got[k], want[k], f"{where}.{k}", rel)
    elif isinstance(want, (list, tuple)):
        assert isinstance(got, (list, tuple)) and len(got) == len(want), (where, got, want)
        for i, (g, w) in enumerate(zip(got, want)):
            assert_close(g, w, f"{where}[{i}]", rel)
    elif isinstance(want, float):
        assert isinstance(got, (int, float)) and abs(got - want) <= rel * max(1.0, abs(want)), (where, got, want)
    else:
        assert got == want, (where, got, want)
