"""``jacserve bench``: its arguments, the models it loads, its text and its figure.

The timing harness is :mod:`jacserve.verify.bench`; this module is the command around it.
``python -m jacserve.cli.bench`` runs it on its own.
"""

from __future__ import annotations

import os
import sys

from .. import __version__
from ..core.errors import InputError
from ..present import text as render
from ..verify.bench import (
    BATCH_PATHS,
    DEFAULT_BATCHES,
    DEFAULT_MODELS,
    PEERS,
    SINGLE_ROUNDS,
    chain_urdf,
    measure,
    scaling_batch,
    scaling_joints,
)

#: Joint counts of the generated chains and batch sizes of ``--scaling``.
SCALING_JOINTS = (6, 12, 25, 50, 100)
SCALING_BATCHES = (1000, 10_000, 100_000, 1_000_000, 10_000_000)

# DEFAULT_BATCHES, DEFAULT_MODELS and PEERS are re-exported: this module serves old `jacserve.bench` callers.
__all__ = [
    "DEFAULT_BATCHES",
    "DEFAULT_MODELS",
    "PEERS",
    "SCALING_BATCHES",
    "SCALING_JOINTS",
    "add_arguments",
    "run",
    "scaling",
    "throughput_figure",
]


def add_arguments(parser) -> None:
    """Add ``jacserve bench``'s arguments to an ``argparse`` (sub)parser."""
    parser.add_argument(
        "models",
        nargs="*",
        metavar="MODEL",
        help=f"models to time: URDF, .xacro or MJCF .xml paths, bundled or example-robot-data names "
        f"(default: {' '.join(DEFAULT_MODELS)})",
    )
    parser.add_argument(
        "--batch",
        type=int,
        nargs="+",
        action="extend",
        metavar="N",
        help=f"batch sizes (default: {' '.join(str(n) for n in DEFAULT_BATCHES)})",
    )
    parser.add_argument(
        "--repeats",
        type=int,
        default=5,
        help="interleaved timed rounds per figure (single calls: at least 25); best, median and "
        "spread kept (default 5)",
    )
    parser.add_argument("--frame", help="end-effector frame (default: each model's tip)")
    parser.add_argument("--seed", type=int, default=0, help="random seed of the configurations (default 0)")
    parser.add_argument("--peers", action="store_true", help="also time installed peer libraries")
    parser.add_argument("--plot", metavar="FILE.png", help="write throughput vs N per path as a PNG")
    parser.add_argument(
        "--scaling",
        action="store_true",
        help="also time cost vs joints (generated 6..100-joint chains) and vs N up to 1e7 (bounded memory)",
    )
    parser.add_argument("--json", action="store_true", help="machine-readable JSON on stdout")


def _batches(args) -> tuple[int, ...]:
    batches = tuple(args.batch) if getattr(args, "batch", None) else DEFAULT_BATCHES
    if any(not 1 <= b <= 10_000_000 for b in batches):
        raise InputError("--batch sizes must be between 1 and 10000000")
    return batches


def run(args) -> tuple[dict, str]:
    """Run the benchmark described by ``args`` (see :func:`add_arguments`); return (JSON dict, text)."""
    from ..robot import load

    models = tuple(getattr(args, "models", None) or DEFAULT_MODELS)
    batches = _batches(args)
    repeats = int(getattr(args, "repeats", 5) or 5)
    if not 1 <= repeats <= 1000:
        raise InputError("--repeats must be between 1 and 1000")
    seed = int(getattr(args, "seed", 0) or 0)
    plot = getattr(args, "plot", None)
    if plot and not os.path.isdir(os.path.dirname(os.path.abspath(plot))):
        raise InputError(f"the directory of --plot does not exist: {os.path.dirname(os.path.abspath(plot))}")
    from .common import progress

    def loaded(update):
        """Each model loaded when its turn comes, the progress bar advanced per model."""
        for k, name in enumerate(models):
            update(k, len(models), name)
            yield name, load(name)
        update(len(models), len(models))

    with progress(args, "bench: models") as update:
        data = measure(
            loaded(update),
            batches,
            repeats,
            seed=seed,
            frame=getattr(args, "frame", None),
            peers=bool(getattr(args, "peers", False)),
            jacserve_version=__version__,
        )
    if getattr(args, "scaling", False):
        data["scaling"] = scaling(repeats, seed)
    if plot:
        with open(plot, "wb") as fh:
            fh.write(throughput_figure(data))
        data["plot"] = str(plot)
    return data, _text(data)


def scaling(repeats: int, seed: int = 0) -> dict:
    """Cost vs joints (generated chains, N = 10,000) and vs N (UR5, up to 1e7 in bounded memory)."""
    from ..robot import load, load_urdf

    chains = ((n, load_urdf(chain_urdf(n, seed), name=f"chain-{n}")) for n in SCALING_JOINTS)
    return {
        "joints": scaling_joints(chains, 10_000, repeats, seed),
        "batch": scaling_batch(load("ur5"), SCALING_BATCHES, repeats, seed=seed),
    }


def _text(data: dict) -> str:
    v, st = data["versions"], data["fast_path"]
    lines = [
        f"jacserve bench — Python {v['python']}, NumPy {v['numpy']}, Pinocchio {v['pinocchio']}, "
        f"numba {v['numba'] or 'not installed'}",
        f"machine: {data['machine']['platform']}, {data['machine']['cpu_count']} CPUs; fast path: "
        f"{st['backend']} on {data['threads']['fast']} thread(s)"
        + (f" ({st['reason']})" if st["reason"] else ""),
        f"{data['repeats']} interleaved rounds after a warm-up (single calls: at least {SINGLE_ROUNDS}; "
        "median, best run, spread = median/best - 1); "
        "conventional form [v; w] in the base frame",
    ]
    for name, entry in data["models"].items():
        lines += _model_text(name, entry)
    if "scaling" in data:
        lines += _scaling_text(data["scaling"])
    for warning in data.get("warnings", []):
        lines.append(f"warning: {warning}")
    if data.get("plot"):
        lines += ["", f"plot written to {data['plot']}"]
    return "\n".join(lines)


def _loop_note(single: dict) -> str:
    """The single-call table's footnote: how the calls were made, and the bare loop's own cost."""
    loop = next(iter(single.values()), {}).get("loop_us_per_call")
    if loop is None:
        return ""
    return f"(each call bound once, in a bare loop; the loop alone: {loop:.3f} µs per call, in every figure)"


def _model_text(name: str, entry: dict) -> list[str]:
    lines = [
        "",
        f"{name} (n = {entry['n']}, frame {entry['frame']})",
        "",
        "single call:",
        render.table(
            ["path", "µs/Jacobian", "best run", "spread", "× Pinocchio", "best × best"],
            [
                [
                    path,
                    f"{r['us_per_call']:.2f}",
                    f"{r['best_us_per_call']:.2f}",
                    f"{r.get('spread', 0.0):.0%}",
                    f"{r['ratio_to_pinocchio']:.2f}",
                    f"{r.get('best_ratio_to_pinocchio', r['ratio_to_pinocchio']):.2f}",
                ]
                for path, r in entry["single"].items()
            ],
        ),
        _loop_note(entry["single"]),
        "",
        "batched (Jacobians/s; ratio to the Pinocchio computeFrameJacobian loop; each timed run right after"
        " an untimed run of the same path):",
    ]
    rows = [
        [
            N,
            path,
            f"{r['jacobians_per_s']:.3g}",
            f"{r['best_jacobians_per_s']:.3g}",
            f"{r.get('spread', 0.0):.0%}",
            f"{r['us_per_jacobian']:.3f}",
            f"{r['ratio_to_pinocchio']:.1f}",
            f"{r.get('best_ratio_to_pinocchio', r['ratio_to_pinocchio']):.1f}",
            f"{r['max_abs_error']:.1e}",
        ]
        for N, rec in entry["batched"].items()
        for path, r in rec.items()
    ]
    headers = [
        "N",
        "path",
        "Jacobians/s",
        "best run",
        "spread",
        "µs/Jacobian",
        "× Pinocchio",
        "best × best",
        "max |err|",
    ]
    lines.append(render.table(headers, rows))
    lines += _second_order_text(entry.get("second_order", {}))
    lines += _peers_text(entry.get("peers", {}))
    return lines


def _second_order_text(second: dict) -> list[str]:
    """The batched J̇ and accelerations beside their Pinocchio loops: rates, ratios, errors."""
    rows = [
        [
            N,
            path,
            f"{r['per_s']:.3g}",
            f"{r['best_per_s']:.3g}",
            f"{r.get('spread', 0.0):.0%}",
            f"{r['us_per_item']:.3f}",
            f"{r['ratio_to_baseline']:.1f}",
            f"{r['best_ratio_to_baseline']:.1f}",
            f"{r['max_abs_error']:.1e}",
        ]
        for N, rec in second.items()
        for path, r in rec.items()
    ]
    if not rows:
        return []
    headers = [
        "N",
        "path",
        "per s",
        "best run",
        "spread",
        "µs each",
        "× Pinocchio",
        "best × best",
        "max |err|",
    ]
    return [
        "",
        "second order (J̇ conventional, ratio to the computeJointJacobiansTimeVariation + "
        "getFrameJacobianTimeVariation loop; accelerations [a; α], ratio to the forwardKinematics(q, q̇, q̈) + "
        "getFrameClassicalAcceleration loop):",
        render.table(headers, rows),
    ]


def _peers_text(peers: dict) -> list[str]:
    """The peers' figures: best and median, both ratios to the Pinocchio loop of their rounds, errors."""
    lines, rows = [], []
    for peer, rec in peers.items():
        if rec["status"] != "ok":
            lines.append(f"peer {peer}: {rec['status']} — {rec['note']}")
            continue
        lines.append(f"peer {peer} {rec.get('version') or ''}: {rec.get('api', '')}")
        for N, r in rec["batches"].items():
            timed = r.get("n_timed", int(N))
            rows.append(
                [
                    N if timed == int(N) else f"{N} (timed at {timed})",
                    peer,
                    f"{r['jacobians_per_s']:.3g}",
                    f"{r['best_jacobians_per_s']:.3g}",
                    f"{r.get('spread', 0.0):.0%}",
                    f"{r['ratio_to_pinocchio']:.3f}",
                    f"{r.get('best_ratio_to_pinocchio', r['ratio_to_pinocchio']):.3f}",
                    "—" if r["max_abs_error"] is None else f"{r['max_abs_error']:.1e}",
                ]
            )
    if rows:
        headers = ["N", "peer", "Jacobians/s", "best run", "spread", "× Pinocchio", "best × best"]
        lines += ["peers (ratios to the Pinocchio loop timed in the same rounds):"]
        lines.append(render.table([*headers, "max |err|"], rows))
    return lines


def _scaling_text(sc: dict) -> list[str]:
    rows = [
        [
            n,
            path,
            f"{r['best_jacobians_per_s']:.3g}",
            f"{r['ns_per_jacobian_per_joint']:.1f}",
            f"{r['best_ratio_to_pinocchio']:.1f}",
        ]
        for n, rec in sc["joints"].items()
        for path, r in rec.items()
    ]
    lines = ["", "cost vs joints (generated chains, N = 10000; best runs):"]
    lines.append(render.table(["n", "path", "Jacobians/s", "ns/Jacobian/joint", "best × best"], rows))
    b = sc["batch"]
    rows = [
        [N, path, f"{r['best_jacobians_per_s']:.3g}", f"{r['jacobians_per_s']:.3g}"]
        for N, rec in b["batches"].items()
        for path, r in rec.items()
    ]
    lines += ["", f"cost vs N ({b['model']}; above {b['chunk']}: chunks into one reused buffer):"]
    lines.append(render.table(["N", "path", "best Jacobians/s", "median"], rows))
    return lines


def throughput_figure(data: dict) -> bytes:
    """PNG: throughput [Jacobians/s] vs batch size N per path, one panel per model (log-log)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..present.plots import png

    models = list(data["models"].items())
    extra = 2 if "scaling" in data else 0
    panels = len(models) + extra
    fig, axes = plt.subplots(1, panels, figsize=(5.2 * panels, 4.4), squeeze=False)
    for ax, (name, entry) in zip(axes[0], models):
        _model_panel(ax, name, entry)
    if extra:
        _scaling_panels(axes[0][len(models)], axes[0][len(models) + 1], data["scaling"])
    st = data["fast_path"]
    fig.suptitle(
        f"Jacobian throughput — {data['machine']['machine']}, {data['machine']['cpu_count']} CPUs, "
        f"fast path {st['backend']} on {data['threads']['fast']} thread(s)"
    )
    return png(fig)


def _model_panel(ax, name: str, entry: dict) -> None:
    Ns = [int(n) for n in entry["batched"]]
    for path in BATCH_PATHS:
        ax.loglog(Ns, [entry["batched"][str(n)][path]["jacobians_per_s"] for n in Ns], "o-", label=path)
    for peer, rec in entry.get("peers", {}).items():
        if rec.get("status") == "ok":
            pNs = [int(n) for n in rec["batches"]]
            rates = [rec["batches"][str(n)]["jacobians_per_s"] for n in pNs]
            ax.loglog(pNs, rates, "s--", label=peer)
    ax.set_title(f"{name} (n = {entry['n']}, frame {entry['frame']})")
    ax.set_xlabel("batch size N [configurations]")
    ax.set_ylabel("throughput [Jacobians/s]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="small")


def _scaling_panels(ax_n, ax_N, sc: dict) -> None:
    ns = [int(n) for n in sc["joints"]]
    for path in ("pinocchio", "fast", "fast-fresh"):
        rates = [sc["joints"][str(n)][path]["best_jacobians_per_s"] for n in ns]
        ax_n.loglog(ns, rates, "o-", label=path)
    ax_n.set_title("cost vs joints (generated chains, N = 10000)")
    ax_n.set_xlabel("joints n")
    ax_n.set_ylabel("throughput [Jacobians/s], best run")
    ax_n.grid(True, which="both", alpha=0.3)
    ax_n.legend(fontsize="small")
    b = sc["batch"]["batches"]
    for path in ("pinocchio", "fast-out", "fast-fresh"):
        Ns = [int(N) for N in b if path in b[N]]
        ax_N.loglog(Ns, [b[str(N)][path]["best_jacobians_per_s"] for N in Ns], "o-", label=path)
    ax_N.set_title(f"cost vs N ({sc['batch']['model']}; chunked above {sc['batch']['chunk']})")
    ax_N.set_xlabel("batch size N [configurations]")
    ax_N.set_ylabel("throughput [Jacobians/s], best run")
    ax_N.grid(True, which="both", alpha=0.3)
    ax_N.legend(fontsize="small")


def _main() -> int:  # pragma: no cover - `python -m jacserve.cli.bench` for a quick look
    import argparse
    import json

    from ..core.results import jsonable

    p = argparse.ArgumentParser(prog="python -m jacserve.cli.bench")
    add_arguments(p)
    a = p.parse_args()
    d, t = run(a)
    sys.stdout.write((json.dumps(jsonable(d), indent=2) if a.json else t) + "\n")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(_main())
