"""Before/after renders of the orient tool on real meshes: tilted in, upright out.

    python experiments/render_orient.py [--checkpoint assets/models/orient] [--n 12]
           [--out assets/orient_examples.png]

Test-split meshes of Sweet Home 3D and FlightGear (half each, evenly spaced over each split) are
turned by the same seeded uniform random rotations as in ``experiments/orient_files.py`` and
oriented with ``Orienter.orient_mesh`` (the tool's own code, TTA as the CLI's default).  Row 1:
the tilted input with the predicted up (red arrow) and the true up (green, dashed).  Row 2: the
output, where the predicted up is +Z, with the remaining error and the confidence.

``--alternatives``: what ``orient --write-alternatives`` gives a reviewer.  The first ``--n`` meshes
of Sweet Home 3D's default catalog (no model trained on it; ``--jar``) that the tool flags to check
(``p_correct`` < 0.5), turned as above; one row each: the output and the outputs of its
alternatives, each with the true up (green, dashed) and its error.

    python experiments/render_orient.py --alternatives [--n 6] [--out assets/orient_alternatives.png]
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PKGS = os.environ.get("PKGS", "/tmp/pkgs")  # the unpacked Debian packages (README, data commands)
sys.path.insert(0, REPO)
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import paper_common as C  # noqa: E402
from orient_files import seeded_rotation, synthetic_meshes, test_meshes  # noqa: E402

from upright_jax.data.dataset import atomic_write  # noqa: E402
from upright_jax.orient import Orienter  # noqa: E402
from upright_jax.orient.geometry import angle_deg  # noqa: E402


def draw(ax, mesh, arrows, title, max_faces=4000, seed=0):
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    v = np.asarray(mesh.vertices, np.float64)
    c = (v.min(0) + v.max(0)) / 2
    r = np.linalg.norm(v - c, axis=1).max() or 1.0
    v = (v - c) / r
    f = np.asarray(mesh.faces)
    if len(f) > max_faces:
        f = f[np.random.default_rng(seed).choice(len(f), max_faces, replace=False)]
    tri = v[f]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True) + 1e-12
    shade = 0.35 + 0.65 * np.abs(n @ np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8]))
    pc = Poly3DCollection(tri, facecolors=np.c_[shade * 0.55, shade * 0.65, shade * 0.85], edgecolors="none")
    ax.add_collection3d(pc)
    for vec, color, style in arrows:
        ax.quiver(0, 0, 0, *(1.3 * np.asarray(vec)), color=color, linestyle=style, linewidth=2,
                  arrow_length_ratio=0.15)
    for s in (ax.set_xlim, ax.set_ylim, ax.set_zlim):
        s(-1, 1)
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(elev=15, azim=-60)
    ax.set_axis_off()
    ax.set_title(title, fontsize=7)


def model_label(o) -> str:
    """The orienter's model, relative to the repository where it lies inside it, and its TTA."""
    ckpt = o.checkpoint or "?"
    return f"{os.path.relpath(ckpt, REPO) if ckpt.startswith(REPO) else ckpt}, TTA {o.tta}"


def save_png(fig, path: str, dpi: int) -> None:
    fig.tight_layout()
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=dpi, format="png"), suffix=".png")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--checkpoint", default=None, help="default: the shipped assets/models/orient")
    ap.add_argument("--n", type=int, default=None, help="default 12 (--smoke: 2)")
    ap.add_argument("--tta", type=int, default=None, help="default 4 (--smoke: 1)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--sh3d-root", default=os.path.join(PKGS, "sweethome3d-furniture"))
    ap.add_argument("--fg-root", nargs="+",
                    default=[os.path.join(PKGS, "flightgear-data-models"), os.path.join(PKGS, "flightgear-data-ai")])
    ap.add_argument("--out", default=None, help="default: assets/orient_examples.png, or "
                    "assets/orient_alternatives.png with --alternatives")
    ap.add_argument("--alternatives", action="store_true", help="the flagged files' outputs and alternatives")
    ap.add_argument("--jar", default=os.path.join(PKGS, "sweethome3d", "usr", "share", "sweethome3d", "sweethome3d.jar"),
                    help="Sweet Home 3D's jar (package sweethome3d), for --alternatives")
    ap.add_argument("--smoke", action="store_true",
                    help=C.SMOKE_HELP + "; synthetic meshes instead of the collections (with --alternatives: "
                         "every file, flagged or not)")
    args = ap.parse_args(argv)
    args.n = args.n or (2 if args.smoke else 12)
    args.tta = args.tta or (1 if args.smoke else 4)
    if args.smoke:
        args.out = args.out or os.path.join(C.smoke_out("render_orient"), "orient.png")
    if args.alternatives:
        return render_alternatives(args)
    args.out = args.out or os.path.join(REPO, "assets", "orient_examples.png")

    import trimesh

    from upright_jax.data.loaders import load_flightgear, load_sweethome3d

    half = (args.n + 1) // 2
    picks = []
    for label, loader, root, k in (("sh3d_mesh", load_sweethome3d, args.sh3d_root, half),
                                   ("fg_mesh", load_flightgear, args.fg_root, args.n - half)):
        ms = synthetic_meshes(4) if args.smoke else test_meshes(loader, root, 0)
        sel = np.linspace(0, len(ms) - 1, k).astype(int) if k else []
        picks += [(label, ms[i]) for i in sel]
    o = Orienter(checkpoint=args.checkpoint, tta=args.tta)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cols = len(picks)
    fig = plt.figure(figsize=(1.9 * cols, 4.4))
    errs = []
    for i, (label, (name, cat, m)) in enumerate(picks):
        Q = seeded_rotation(args.seed, name, label)
        tilted = trimesh.Trimesh(m.vertices @ Q.T, m.faces, process=False)
        truth = Q[:, 2]
        out, r = o.orient_mesh(tilted)
        err = angle_deg(r.up, truth)
        errs.append(err)
        short = name.split("/")[-1].split("#")[-1][:18]
        draw(fig.add_subplot(2, cols, i + 1, projection="3d"), tilted,
             [(r.up, "red", "-"), (truth, "green", "--")],
             f"{short}\n{cat[:14]}, tilt {angle_deg([0, 0, 1], truth):.0f}°")
        draw(fig.add_subplot(2, cols, cols + i + 1, projection="3d"), out,
             [([0, 0, 1], "red", "-"), (r.rotation @ truth, "green", "--")],
             f"error {err:.1f}°, conf {r.confidence:.2f}\n{r.steps} turns")
    fig.suptitle("python -m upright_jax.orient on test-split meshes. Top: the tilted input, red = predicted up, "
                 "green dashed = true up. Bottom: the output.\n"
                 f"Model {model_label(o)}; median error {np.median(errs):.1f}°", fontsize=8)
    save_png(fig, args.out, dpi=90)
    e = np.asarray(errs)
    print(f"wrote {args.out}: {len(e)} meshes, error median {np.median(e):.1f}°, within 15° {np.mean(e <= 15):.2f}")


def render_alternatives(args):
    import matplotlib
    import trimesh

    from upright_jax.data.loaders import load_sweethome3d
    from upright_jax.orient.core import CHECK_BELOW

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_path = args.out or os.path.join(REPO, "assets", "orient_alternatives.png")
    o = Orienter(checkpoint=args.checkpoint, tta=args.tta)
    rows, seen = [], 0
    meshes = synthetic_meshes(args.n) if args.smoke else test_meshes(load_sweethome3d, args.jar, 0, only_split=None)
    for name, cat, m in meshes:
        Q = seeded_rotation(args.seed, name, "sh3dd_mesh")  # as orient_files.py turns them
        tilted = trimesh.Trimesh(m.vertices @ Q.T, m.faces, process=False)
        _, r = o.orient_mesh(tilted)
        seen += 1
        flagged = r.p_correct is not None and r.p_correct < CHECK_BELOW
        if (flagged or args.smoke) and r.alternatives:
            rows.append((name, cat, tilted, Q[:, 2], r))
        if len(rows) == args.n:
            break
    if not rows:
        print(f"no file of the {seen} has alternatives{' and is flagged to check' if not args.smoke else ''}; "
              f"nothing drawn, {out_path} not written")
        return
    cols = 1 + max(len(r.alternatives) for *_, r in rows)
    fig = plt.figure(figsize=(2.3 * cols, 2.3 * len(rows) + 0.6))
    found = 0
    for i, (name, cat, tilted, truth, r) in enumerate(rows):
        short = name.split("/")[-1].split("#")[-1][:22]
        options = [("answer", r.rotation, r.up, r.p_correct)] + [
            (f"alternative {k}", a["rotation"], a["up"], None) for k, a in enumerate(r.alternatives, 1)]
        errs = [angle_deg(u, truth) for _, _, u, _ in options]
        found += min(errs) <= 15
        for j, ((what, R, u, p), err) in enumerate(zip(options, errs)):
            out = trimesh.Trimesh(tilted.vertices @ np.asarray(R).T, tilted.faces, process=False)
            extra = f", p_correct {p:.2f}" if p is not None else ""
            draw(fig.add_subplot(len(rows), cols, i * cols + j + 1, projection="3d"), out,
                 [([0, 0, 1], "red", "-"), (np.asarray(R) @ truth, "green", "--")],
                 f"{short if j == 0 else ''}\n{what}: error {err:.0f}°{extra}")
    fig.suptitle("orient --write-alternatives on files it flags to check\n(Sweet Home 3D default catalog, never "
                 "trained on). Each row: the output, then its alternatives;\nred = the up it was turned to, green "
                 f"dashed = the true up. Model {model_label(o)};\nthe right one is among them in {found} of "
                 f"{len(rows)} rows", fontsize=8)
    save_png(fig, out_path, dpi=80)
    print(f"wrote {out_path}: the first {len(rows)} flagged of {seen} meshes; the right up among the answer and "
          f"its alternatives in {found}")


if __name__ == "__main__":
    main()
