"""Command-line options and start-up shared by the training scripts (train_lidar.py,
train_rgb.py, train_det.py): one place for the held-out seeds, the time budget and the seeding, so
that every network is trained and recorded the same way.
"""
import argparse
import os

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))


def training_parser(kind, minutes, batch, fine_tuning=False, arch_help=None):
    """The options every trainer has; `kind` names the default output folder runs/KIND.
    fine_tuning adds --warmup, --arch and --init (the segmenters)."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default=os.path.join(HERE, "data"))
    ap.add_argument("--out", default=os.path.join(HERE, "runs", kind))
    ap.add_argument("--test-seed", type=int, default=11, help="held out, never read here")
    ap.add_argument("--val-seed", type=int, default=20, help="held out, periodic check")
    ap.add_argument("--minutes", type=float, default=minutes)
    ap.add_argument("--batch", type=int, default=batch)
    ap.add_argument("--lr", type=float, default=3e-3)
    ap.add_argument("--eval-every-min", type=float, default=10)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    if fine_tuning:
        ap.add_argument("--warmup", type=int, default=100)
        ap.add_argument("--arch", default="{}", help=arch_help or "JSON kwargs of the network")
        ap.add_argument("--init", default="", help="start from this checkpoint (fine-tuning)")
    return ap


def start_training(args):
    """Threads and seeds from the options, the output folder; returns the numpy generator."""
    import torch

    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    os.makedirs(args.out, exist_ok=True)
    return np.random.default_rng(args.seed)
