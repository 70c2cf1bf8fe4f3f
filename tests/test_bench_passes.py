"""The bench's two passes: each path keeps its faster pass and the ratios are recomputed from those."""

from __future__ import annotations

from jacserve.verify.bench import _better


def _batched(pin_best, fast_best, error):
    rec = lambda best: {"jacobians_per_s": best * 0.9, "best_jacobians_per_s": best, "max_abs_error": error}  # noqa: E731
    return {"100": {"pinocchio": rec(pin_best), "fast": rec(fast_best)}}


def _single(pin_best):
    rec = lambda best: {"us_per_call": best * 1.1, "best_us_per_call": best}  # noqa: E731
    return {"pinocchio": rec(pin_best), "robot.jacobian": rec(3.0)}


def test_a_slow_baseline_in_one_pass_does_not_flatter_the_ratio():
    slow = {"single": _single(2.0), "batched": _batched(5e5, 1.2e7, 1e-16)}  # the baseline caught slow
    quick = {"single": _single(1.0), "batched": _batched(8e5, 1.1e7, 3e-16)}
    merged = _better(slow, quick)
    pin, fast = merged["batched"]["100"]["pinocchio"], merged["batched"]["100"]["fast"]
    assert pin["best_jacobians_per_s"] == 8e5 and fast["best_jacobians_per_s"] == 1.2e7
    assert fast["best_ratio_to_pinocchio"] == 1.2e7 / 8e5  # not 1.2e7 / 5e5
    assert fast["max_abs_error"] == 3e-16  # the worse of the two passes
    single = merged["single"]["robot.jacobian"]
    assert merged["single"]["pinocchio"]["best_us_per_call"] == 1.0
    assert single["best_ratio_to_pinocchio"] == 3.0 / 1.0
