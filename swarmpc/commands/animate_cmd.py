"""``swarmpc animate DIR``: a 3-D animation of a result directory (GIF, or MP4 with ffmpeg).

Errors are not caught here: a :class:`~swarmpc.framework.core.errors.ConfigurationError` (bad
``--fps`` / ``--every`` / ``--format`` / ``--out``, missing or incomplete directory) reaches
:func:`swarmpc.cli.main`, which prints it as one line and exits with code 2.
"""

from __future__ import annotations

import argparse

from swarmpc.framework.analysis.animation import animate


def cmd_animate(args: argparse.Namespace) -> int:
    """Write the animation and print its path (the only line on stdout, as ``swarmpc plot``).

    Parameters
    ----------
    args
        ``directory``, ``out`` (or None), ``format`` (auto, gif, mp4), ``fps`` (1..60) and
        ``every`` (>= 1).

    Returns
    -------
    int
        0.
    """
    path = animate(args.directory, args.out, args.format, args.fps, args.every)
    print(path)
    return 0
