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

# subcommand -> (module that defines register(subparsers) and sets args.run, its line in `--help`)
_SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "tasks": ("sdp_drake.systems.tasks_cli", "list the tasks and their instructions"),
    "collect": ("sdp_drake.systems.collect_cli", "collect expert demonstrations into an HDF5 file (LIBERO layout)"),
    "render": ("sdp_drake.systems.render", "render the camera frames of state files (collect --images none) into LIBERO files"),
    "train": ("sdp_drake.policy.train", "train a policy on HDF5 demonstrations"),
    "plot-log": ("sdp_drake.policy.plot_log", "draw a training run's log.json as a PNG"),
    "eval": ("sdp_drake.systems.evaluate", "evaluate a policy checkpoint (or the expert) in closed loop"),
    "sim": ("sdp_drake.systems.sim_cli", "simulate one instruction with a policy in the station"),
    "compare": ("sdp_drake.comparison", "one table of several `sdp-drake eval` results"),
    "targets": ("sdp_drake.targets", "the robust policy's targets, met or missed, from an evaluation suite"),
    "skill-report": ("sdp_drake.systems.skill_report", "skill timeline, router scores, a forced skill, prompt similarity"),
    "diagnose": ("sdp_drake.systems.diagnose", "probes of a policy's behaviour: trace an episode, probe its skills"),
    "export": ("sdp_drake.lerobot_export", "write demonstration files in another tool's format (LeRobot)"),
}


def build_parser(argv: list[str]) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="sdp-drake", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    # Only import the module of the chosen subcommand (fast --help, no Drake for `train`).
    chosen = next((a for a in argv if a in _SUBCOMMANDS), None)
    for name, (module, summary) in _SUBCOMMANDS.items():
        if name == chosen:
            importlib.import_module(module).register(sub)
        else:
            sub.add_parser(name, help=summary)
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
