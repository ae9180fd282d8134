"""``rodplan show OUT_DIR``: a storyboard, the path in the chart and an animation of a plan."""

from __future__ import annotations

import argparse
import os

from .. import checks
from .common import EXIT_OK, option

HELP = "draw a plan: storyboard, path in the chart, animation"
#: the animation's file in OUT_DIR when --gif is given without a file name
DEFAULT_ANIMATION = "animation.gif"
DEFAULT_FRAMES = 60


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("out_dir", metavar="OUT_DIR", help="a directory written by `rodplan plan`")
    p.add_argument("--png", metavar="FILE",
                   help="storyboard image (default: OUT_DIR/storyboard.png)")
    p.add_argument("--chart", metavar="FILE",
                   help="the path in the chart, moments and forces against s "
                        "(default: OUT_DIR/chart.png)")
    p.add_argument("--gif", metavar="FILE", nargs="?", const="",
                   help="also write an animation: .gif (Pillow) or .mp4 (needs ffmpeg); "
                        f"without FILE, OUT_DIR/{DEFAULT_ANIMATION}")
    p.add_argument("--frames", metavar="N", default=str(DEFAULT_FRAMES),
                   help=f"animation frames (default {DEFAULT_FRAMES})")
    p.add_argument("--window", action="store_true",
                   help="also open the storyboard in a window (needs a display)")


def run(args: argparse.Namespace) -> int:
    from .. import plots
    from ..atomic import check_output_file

    frames = option(args.frames, "--frames", checks.integer, int, low=2)
    out = plots.load_plan_output(args.out_dir)
    png = args.png or os.path.join(args.out_dir, "storyboard.png")
    chart = args.chart or os.path.join(args.out_dir, "chart.png")
    gif = None if args.gif is None else args.gif or os.path.join(args.out_dir, DEFAULT_ANIMATION)
    for opt, path in (("--png", png), ("--chart", chart), ("--gif", gif)):
        if path:
            check_output_file(path, opt)
    written = [plots.storyboard(out, png), plots.chart_plot(out, chart)]
    if gif is not None:
        written.append(plots.animation(out, gif, frames=frames))
    print(f"wrote {', '.join(written)}")
    if args.window:
        plots.open_window(written[0])
    return EXIT_OK

