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


def test_second_order_keeps_each_paths_faster_pass_and_its_ratio_to_its_own_loop():
    rec = lambda best, base: {"per_s": best * 0.9, "best_per_s": best, "baseline": base}  # noqa: E731
    dot, acc = "pinocchio-jacobian-dot", "pinocchio-acceleration"

    def entry(pin, fast):
        so = {dot: rec(pin, dot), "fast-jacobians-dot": rec(fast, dot), acc: rec(1e5, acc)}
        so["fast-accelerations"] = rec(2e6, acc)
        return {**{"single": _single(1.0), "batched": _batched(8e5, 1e7, 0.0)}, "second_order": {"100": so}}

    merged = _better(entry(2e5, 5e6), entry(4e5, 4e6))["second_order"]["100"]
    assert merged[dot]["best_per_s"] == 4e5 and merged["fast-jacobians-dot"]["best_per_s"] == 5e6
    assert merged["fast-jacobians-dot"]["best_ratio_to_baseline"] == 5e6 / 4e5
    assert merged["fast-accelerations"]["best_ratio_to_baseline"] == 2e6 / 1e5  # its own loop's


def test_second_order_records_compare_each_batched_path_with_its_pinocchio_loop():
    import numpy as np

    import jacserve
    from jacserve.verify.bench import SECOND_ORDER_PATHS, Case, second_order

    r = jacserve.load("ur5")
    out = second_order(Case(r, "tool0", np.random.default_rng(0), 200), [200], 1)["200"]
    assert list(out) == list(SECOND_ORDER_PATHS)
    for name, rec in out.items():
        assert rec["baseline"] == SECOND_ORDER_PATHS[name]
        assert rec["max_abs_error"] <= 1e-12 * 100, (name, rec["max_abs_error"])  # |J̇| up to ~100 here
        assert rec["per_s"] > 0 and rec["repeats"] >= 1
    assert out["pinocchio-jacobian-dot"]["ratio_to_baseline"] == 1.0
