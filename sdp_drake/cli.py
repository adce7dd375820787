"""The ``sdp-drake`` command line.

Each subcommand lives in the module of its idea and registers itself through a
``register(subparsers)`` function; this file only collects them, so that
``sdp-drake --help`` does not import Drake or torch.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from sdp_drake.errors import CliError

# subcommand -> module that defines register(subparsers) and sets args.run
_SUBCOMMANDS: dict[str, str] = {
    "tasks": "sdp_drake.systems.tasks_cli",
    "collect": "sdp_drake.systems.collect",
    "render": "sdp_drake.systems.render",
    "train": "sdp_drake.policy.train",
    "plot-log": "sdp_drake.policy.plot_log",
    "eval": "sdp_drake.systems.evaluate",
    "sim": "sdp_drake.systems.sim_cli",
    "compare": "sdp_drake.comparison",
    "targets": "sdp_drake.targets",
    "skill-report": "sdp_drake.systems.skill_report",
    "diagnose": "sdp_drake.systems.diagnose",
    "export": "sdp_drake.lerobot_export",
}


def add_sampler_arguments(p: argparse.ArgumentParser) -> None:
    """--denoise-steps and --sigma-range, the diffusion sampler's settings (eval and sim)."""
    p.add_argument("--denoise-steps", type=int, default=None, metavar="N",
                   help="diffusion sampling steps per chunk (default: the checkpoint's, N_d = 4)")
    p.add_argument("--sigma-range", type=float, nargs=2, default=None, metavar=("MIN", "MAX"),
                   help="the sampler's noise levels, log-spaced from MAX down to MIN (default: the "
                        "checkpoint's: 0.05 2.5, or 0.001 80 for checkpoints trained before that default)")


def build_parser(argv: list[str]) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="sdp-drake", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    # Only import the module of the chosen subcommand (fast --help, no Drake for `train`).
    chosen = next((a for a in argv if a in _SUBCOMMANDS), None)
    for name, module in _SUBCOMMANDS.items():
        if chosen is None or name == chosen:
            importlib.import_module(module).register(sub)
        else:
            sub.add_parser(name)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = build_parser(argv)
    args, extra = parser.parse_known_args(argv)
    # argparse takes a KEY=VALUE list only where it is contiguous: gather the ones given after options
    late = [a for a in extra if "=" in a and not a.startswith("-")]
    if late and isinstance(getattr(args, "overrides", None), list):
        args.overrides += late
        extra = [a for a in extra if a not in late]
    if extra:
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    try:
        return int(args.run(args) or 0)
    except (CliError, FileExistsError, FileNotFoundError, ValueError, KeyError) as exc:
        if os.environ.get("SDP_DRAKE_DEBUG"):
            raise
        msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        print(f"sdp-drake {args.command}: error: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"sdp-drake {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader went away (`| head`): stop quietly, as other CLIs do
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error at exit's flush
        return 141


if __name__ == "__main__":
    sys.exit(main())
