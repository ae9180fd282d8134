"""``rodplan show OUT_DIR``: a storyboard, the path in the chart and an animation of a plan."""

from __future__ import annotations

import argparse
import os

from ..cli import EXIT_OK, register


def _args(p: argparse.ArgumentParser) -> None:
    p.add_argument("out_dir", metavar="OUT_DIR", help="a directory written by `rodplan plan`")
    p.add_argument("--png", metavar="FILE",
                   help="storyboard image (default: OUT_DIR/storyboard.png)")
    p.add_argument("--chart", metavar="FILE",
                   help="the path in the chart, moments and forces against s "
                        "(default: OUT_DIR/chart.png)")
    p.add_argument("--gif", metavar="FILE",
                   help="also write an animation: .gif (Pillow) or .mp4 (needs ffmpeg)")
    p.add_argument("--frames", metavar="N", type=int, default=60,
                   help="animation frames (default 60)")
    p.add_argument("--window", action="store_true",
                   help="also open the storyboard in a window (needs a display)")


def _run(args: argparse.Namespace) -> int:
    from .. import plots
    from ..atomic import check_output_file
    from ..errors import InvalidInputError

    if args.frames < 2:
        raise InvalidInputError(f"--frames: must be >= 2, got {args.frames}")
    out = plots.load_plan_output(args.out_dir)
    png = args.png or os.path.join(args.out_dir, "storyboard.png")
    chart = args.chart or os.path.join(args.out_dir, "chart.png")
    for option, path in (("--png", png), ("--chart", chart), ("--gif", args.gif)):
        if path:
            check_output_file(path, option)
    written = [plots.storyboard(out, png), plots.chart_plot(out, chart)]
    if args.gif:
        written.append(plots.animation(out, args.gif, frames=args.frames))
    print(f"wrote {', '.join(written)}")
    if args.window:
        plots.open_window(written[0])
    return EXIT_OK


register("show", "draw a plan: storyboard, path in the chart, animation", _args, _run)
