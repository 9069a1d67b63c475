"""GPU check: training environment steps/s of the paper configuration on one GPU.

    python experiments/gpu_check.py [--updates 5] [--budget-minutes 8] [--out results/gpu_check]
    python experiments/gpu_check.py --cpu-smoke [--out runs/gpu_check_cpu_smoke]   (or --smoke)

Measures a whole A2C update (rollout + losses + gradient + Adam, ``bench_train.bench``: the median
of ``--updates`` timed updates after one untimed, compiled with ``jax.jit``) of ``configs/paper.py``
(2048 points, PointNet 3→64→128→1024, 20 steps) at batch (``train.num_envs``) 4, 32 and 128, then
the same with the encode-once Vector Neuron encoder (``model.encoder_type = "vn"``, vector channels
21→42→341: ``bench_train.VN_PAPER``) and with the encode-once principal-frame encoder
(``model.encoder_type = "frame"``: ``bench_train.FRAME_PAPER``) and with the direction agent
(``model.encoder_type = "direction"``: ``bench_train.DIRECTION_PAPER``), with XLA's float32 matrix-product rate (8192×8192) for the
fraction achieved.  The implied epoch time is for a
24,000-shape training set, one 20-step episode per shape (480,000 environment steps), beside the
paper's 23 minutes per epoch on its GPU.  Prints the device's name and writes ``OUT.md`` and
``OUT.json``.  A setting still to run when ``--budget-minutes`` (default 8) have passed is skipped
and reported as such; one that fails (out of memory, say) is reported with its error.

``--cpu-smoke`` runs the same code on whatever JAX has (a CPU here) with the ``tiny`` network,
each encoder's row in a tiny form, at the smallest batch only and 2 timed updates, so the script
can be tested without a GPU (in about a third of the time all three batches took); its numbers
say nothing about the paper configuration.  Without it, a machine whose JAX has no GPU is an error.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))
sys.path.insert(0, HERE)

import jax  # noqa: E402

from bench_train import DIRECTION_PAPER, FRAME_PAPER, VN_PAPER, bench, matmul_gflops  # noqa: E402
from upright_jax.config import save_json_atomic  # noqa: E402

BATCHES = (4, 32, 128)
EPOCH_SHAPES = 24_000
PAPER_EPOCH_MIN = 23.0  # the paper's reported training time per epoch on its GPU


def epoch_minutes(env_steps_per_s: float, t_max: int) -> float:
    """Minutes for one epoch of ``EPOCH_SHAPES`` episodes of ``t_max`` steps at this rate."""
    return EPOCH_SHAPES * t_max / env_steps_per_s / 60.0


def device_name() -> str:
    d = jax.devices()[0]
    return f"{getattr(d, 'device_kind', d.platform)} ({d.platform}, {jax.device_count()} device(s))"


#: the encoder rows: (label, overrides) for the paper configuration and for the CPU smoke run
ENCODERS = (("pointnet", []), ("vn", VN_PAPER), ("frame", FRAME_PAPER), ("direction", DIRECTION_PAPER))
SMOKE_ENCODERS = (("pointnet", []), ("vn", ["model.encoder_type=vn", "model.encoder=[8, 16]"]),
                  ("frame", ["model.encoder_type=frame", "model.frame_vectors=8"]),
                  ("direction", ["model.encoder_type=direction", "model.directions=2"]))


def run(config: str, extra: list[str], batches, updates: int, budget_s: float, t0: float | None = None,
        encoder: str = "pointnet") -> list[dict]:
    t0 = time.time() if t0 is None else t0
    rows = []
    for b in batches:
        ov = [f"train.num_envs={b}", *extra]
        if time.time() - t0 > budget_s:
            rows.append({"config": config, "encoder": encoder, "batch": b, "overrides": ov, "skipped": "time budget spent"})
            print(f"batch {b}: skipped (the {budget_s / 60:.0f}-minute budget is spent)", flush=True)
            continue
        t = time.time()
        try:
            r = bench(config, ov, updates)
        except Exception as e:  # noqa: BLE001 - e.g. out of memory at the largest batch: report, go on
            rows.append({"config": config, "encoder": encoder, "batch": b, "overrides": ov,
                         "error": f"{type(e).__name__}: {e}"[:500]})
            print(f"batch {b}: failed ({type(e).__name__}: {str(e)[:200]})", flush=True)
            continue
        r["encoder"] = encoder
        r["epoch_min"] = epoch_minutes(r["env_steps_per_s"], r["t_max"])
        r["seconds"] = time.time() - t
        rows.append(r)
        print(f"{encoder} batch {b}: {r['env_steps_per_s']:.1f} env steps/s, {r['s_per_update'] * 1e3:.1f} ms/update, "
              f"epoch {r['epoch_min']:.1f} min ({r['seconds']:.0f} s with compile)", flush=True)
    return rows


def markdown(report: dict) -> str:
    lines = [f"# GPU check ({report['date']})", "",
             f"Device: **{report['device']}**; {report['host']}; jax {report['jax']}. "
             f"XLA float32 matmul {report['matmul_n']}×{report['matmul_n']}: {report['matmul_gflops']:.0f} GFLOP/s.",
             "", "**CPU smoke run (`--cpu-smoke`, tiny network): these numbers say nothing about the paper "
             "configuration.**" if report["cpu_smoke"] else
             f"Config `{report['config']}` (2048 points, PointNet 3→64→128→1024, 20 steps); epoch = "
             f"{EPOCH_SHAPES:,} shapes × 20 steps; the paper: {PAPER_EPOCH_MIN:.0f} min per epoch.", "",
             "| encoder | batch | env steps/s | ms / update | achieved GFLOP/s | of matmul | epoch (min) | paper epoch (min) |",
             "|---|---|---|---|---|---|---|---|"]
    for r in report["rows"]:
        if "env_steps_per_s" not in r:
            lines.append(f"| {r.get('encoder', 'pointnet')} | {r['batch']} | {r.get('error') or r.get('skipped')} | | | | | |")
            continue
        lines.append(f"| {r.get('encoder', 'pointnet')} | {r['batch']} | {r['env_steps_per_s']:.1f} | {r['s_per_update'] * 1e3:.1f} | "
                     f"{r['achieved_gflops']:.0f} | {r['achieved_gflops'] / report['matmul_gflops']:.2f} | "
                     f"{r['epoch_min']:.1f} | {PAPER_EPOCH_MIN:.0f} |")
    lines += ["", f"Total {report['seconds']:.0f} s.", ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--updates", type=int, default=None, help="timed updates per batch (default 5; smoke 2)")
    ap.add_argument("--budget-minutes", type=float, default=8.0)
    ap.add_argument("--cpu-smoke", "--smoke", dest="cpu_smoke", action="store_true",
                    help="the tiny network on any device (a test); --smoke is the same")
    ap.add_argument("--out", default=None,
                    help="writes OUT.md and OUT.json (default results/gpu_check; smoke: runs/gpu_check_cpu_smoke)")
    args = ap.parse_args(argv)
    t0 = time.time()
    if not args.cpu_smoke and jax.default_backend() != "gpu":
        print(f"error: JAX finds no GPU (backend {jax.default_backend()}: {jax.devices()}); install jax[cuda12] "
              f"on a GPU machine, or pass --cpu-smoke to test the script here", file=sys.stderr)
        return 2
    out = args.out or (os.path.join("runs", "gpu_check_cpu_smoke") if args.cpu_smoke
                       else os.path.join("results", "gpu_check"))
    updates = args.updates or (2 if args.cpu_smoke else 5)
    config, extra = ("tiny", []) if args.cpu_smoke else ("paper", [])
    print(f"device: {device_name()}", flush=True)
    n = 512 if args.cpu_smoke else 8192  # large enough to keep a GPU busy
    peak = matmul_gflops(n, reps=3 if args.cpu_smoke else 10)
    rows, t_rows = [], time.time()
    for b in BATCHES[:1] if args.cpu_smoke else BATCHES:  # each batch with every encoder before the next,
        # so the budget cuts them alike
        for encoder, ov in (SMOKE_ENCODERS if args.cpu_smoke else ENCODERS):
            rows += run(config, [*extra, *ov], [b], updates, args.budget_minutes * 60.0, t_rows, encoder)
    report = {"date": str(datetime.date.today()), "device": device_name(), "jax": jax.__version__,
              "host": f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs",
              "cpu_smoke": args.cpu_smoke, "config": config, "updates": updates, "matmul_n": n, "matmul_gflops": peak,
              "epoch_shapes": EPOCH_SHAPES, "paper_epoch_min": PAPER_EPOCH_MIN, "rows": rows,
              "seconds": time.time() - t0}
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    save_json_atomic(report, out + ".json")
    text = markdown(report)
    with open(out + ".md", "w") as f:
        f.write(text)
    print(text)
    print(f"wrote {out}.md and {out}.json")
    return 0 if any("env_steps_per_s" in r for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
