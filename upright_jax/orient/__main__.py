"""The command line: ``python -m upright_jax.orient INPUT... --out DIR``, and
``python -m upright_jax.orient review OUT_DIR`` (``review.py``: check the flagged files in a browser)."""

from __future__ import annotations

import argparse
import os
import sys

DESCRIPTION = """Stand meshes and point clouds upright with the shipped model. Files: OBJ, PLY, STL, OFF,
GLB/GLTF meshes; PLY (no faces), XYZ/TXT and NPY point clouds. Folders are searched recursively.
Each output is written, in the input's format, under --out at the same relative path.
To check the flagged files by eye in a browser afterwards: python -m upright_jax.orient review DIR."""


def build_parser() -> argparse.ArgumentParser:
    from .core import UPRIGHT_DEG

    p = argparse.ArgumentParser(prog="python -m upright_jax.orient", description=DESCRIPTION)
    p.add_argument("inputs", nargs="+", metavar="INPUT", help="files or folders (searched recursively)")
    p.add_argument("--out", required=True, help="output folder (the inputs' relative layout is kept)")
    p.add_argument("--checkpoint", default=None,
                   help="model: a checkpoint folder or training workdir (default: assets/models/orient)")
    p.add_argument("--up", default="z", choices=["z", "y"], help="the output's up axis (default z; y for glTF "
                   "viewers and game engines)")
    p.add_argument("--roughly-upright", default=None, choices=["z", "y"], metavar="AXIS",
                   help="the inputs are tilted by less than 90 degrees from this axis of their own frame (z, or y "
                        "for OBJ/glTF), never upside down; the model's answer is then kept to that half (the "
                        "default model's defaults.json names the model used: since 2026-12-17 the shipped "
                        "classifier itself; a --checkpoint must be a direction classifier, have an axis head as "
                        "its first guess, or be a hemisphere model)")
    p.add_argument("--axis-aligned", action="store_true",
                   help="each input's up is one of the six signed axes of its own frame (a model exported with "
                        "another up convention, or lying on a side or upside down); the answer is chosen among "
                        "them, so the turn is an exact quarter or half turn (needs a direction classifier, as the "
                        "default model)")
    p.add_argument("--ignore-frame", action="store_true",
                   help="do not take the input's own frame as evidence: by default (without --roughly-upright or "
                        "--axis-aligned) a file whose faces or principal axes lie on its coordinate axes, as most "
                        "modelled files do, gets the model's choice among its six signed axes, exactly as "
                        "--axis-aligned gives every file; with this flag every file gets the free answer")
    p.add_argument("--ranker", nargs="?", const="", default=None, metavar="DIR",
                   help="choose each input's up among candidates from its geometry (its convex hull's support planes, "
                        "its principal axes, the model's modes), ranked by the shipped candidate ranker "
                        "(assets/models/candidates, or DIR): better on kinds of shapes the model never trained on, "
                        "several times slower (README: 'Kinds never seen'; results/orient_files_ranker.md); works "
                        "with every mode")
    p.add_argument("--tta", type=int, default=4, help="test-time augmentation: K copies of each input, each its own sample of the "
                   "surface (and, for an agent, another sign variant of its principal frame or spin about z, as "
                   "it was trained), their answers combined; default 4")
    p.add_argument("--report", default=None, help="report JSON (default: DIR/orient_report.json; with --shard, "
                   "the shard is added to the name)")
    p.add_argument("--suffix", default=None, help="name outputs STEM+S+EXT (needed when --out is an input folder)")
    p.add_argument("--split", action="store_true", help="orient each object of a scene on its own")
    p.add_argument("--rest-on-ground", action="store_true", help="move the lowest point to height 0")
    p.add_argument("--dry-run", action="store_true", help="write only the report")
    p.add_argument("--write-alternatives", action="store_true",
                   help="for each answer to check by hand (p_correct < 0.5, or every answer for a model without a "
                        "calibration), also write the model's next answers (up to 2, at least 45 degrees apart: "
                        "the report's 'alternatives') beside the output as STEM.alt1.EXT, STEM.alt2.EXT; a "
                        "direction classifier names them, as the default model (not with --split or --dry-run)")
    p.add_argument("--shard", default=None, metavar="K/N", help="only every N-th file from the K-th (0 <= K < N), "
                   "in sorted order: for cluster array jobs; each writes its own report")
    p.add_argument("--batch", type=int, default=16, help="clouds per compiled batch (default 16)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.epilog = (f"A predicted tilt under {UPRIGHT_DEG:g} degrees counts as already upright: the file is written "
                "unrotated. Exit status: 0 all done, 1 some file failed, 2 nothing could be done.")
    return p


def report_path(args) -> str:
    path = args.report or os.path.join(args.out, "orient_report.json")
    if args.shard:
        k, n = args.shard.split("/")
        stem, ext = os.path.splitext(path)
        path = f"{stem}.shard{k}of{n}{ext or '.json'}"
    return path


def main(argv=None, orienter=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["review"]:  # the review page (an input named "review" is ./review)
        from .review import main as review_main

        return review_main(argv[1:])
    args = build_parser().parse_args(argv)
    from .core import OrientError, orient_files, parse_shard, summary_line

    try:
        parse_shard(args.shard)
        if args.tta < 1:
            raise OrientError(f"--tta must be at least 1, got {args.tta}")
        rep_path = report_path(args)
        rep = orient_files(args.inputs, args.out, orienter, checkpoint=args.checkpoint, up=args.up, tta=args.tta,
                           roughly_upright=args.roughly_upright, axis_aligned=args.axis_aligned,
                           suffix=args.suffix, split=args.split, rest_on_ground=args.rest_on_ground,
                           dry_run=args.dry_run, shard=args.shard, report=rep_path,
                           write_alternatives=args.write_alternatives, frame_evidence=not args.ignore_frame,
                           progress=not args.no_progress, batch_size=args.batch, ranker=args.ranker)
    except OrientError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    for e in rep["files"]:
        if e["error"]:
            print(f"error: {e['error']}", file=sys.stderr)
    for e in rep["summary"]["errors"]:
        print(f"error: {e}", file=sys.stderr)
    print(summary_line(rep) + f"; report: {rep_path}")
    return 1 if rep["summary"]["failed"] or rep["summary"]["errors"] else 0


if __name__ == "__main__":
    sys.exit(main())
