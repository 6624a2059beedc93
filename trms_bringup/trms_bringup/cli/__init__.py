"""``trms``: one command, verb first, as ``ros2`` is (``trms param set ...`` where ROS 2 has ``ros2 param set ...``).

Each verb is a module's ``main(argv, prog)``; :data:`VERBS` lists them with the line ``trms --help`` prints.
The old ``trms-*`` commands are aliases of the same functions for one release (docs/commands.md).
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable

__all__ = ["VERBS", "main"]

#: verb -> (module, function, one line of help); a verb with sub-verbs maps each to its own module.
VERBS: dict[str, tuple[str, str, str] | dict[str, tuple[str, str, str]]] = {
    "launch": ("trms_bringup.cli.bringup", "main", "start a configuration of the node graph: sim, sim_lockstep, hil, rig, replay, "
               "open_loop (ros2 launch)"),
    "param": ("trms_bringup.cli.param", "main", "list, get, set, describe, dump or load a running node's parameters (ros2 param)"),
    "topic": ("trms_bringup.cli.topic", "main", "list, echo or time the topics of the running graph (ros2 topic)"),
    "bag": ("trms_bringup.cli.bag", "main", "record, play, inspect or export a bag (ros2 bag)"),
    "demo": ("trms_bringup.cli.demo", "main", "the closed loop on the simulator over DDS, its step metrics and plots (make demo)"),
    "experiment": ("trms_bringup.studies.experiments", "main", "a scripted experiment through the graph: steps, staircase, "
                   "static characteristic"),
    "identify": ("trms_identification.report", "main", "identify linear and nonlinear models of a bag or CSV (ARX, ARMAX, output "
                 "error) and write a report"),
    "diagnose": ("trms_identification.diagnosis.cli", "main", "what the simulation gets wrong on a bag or CSV: causes, parameters, "
                 "an extended model"),
    "tune": {
        "": ("trms_bringup.cli.tune", "main", "tune a controller offline against a recording (or the thesis's models)"),
        "nonlinear": ("trms_control.nonlinear_tuning", "main", "tune both axes on the nonlinear model (or an extended one)"),
        "study": ("trms_control.study", "main", "the thesis's 48 tunings: PSO, GA, Nelder-Mead under IAE, ISE, ITAE, ITSE"),
        "payoff": ("trms_bringup.studies.payoff", "main", "gains tuned on the nominal against the diagnosed model, on rigs with "
                   "hidden causes"),
    },
    "rig": {
        "emulator": ("trms_sim.emulator", "main", "a rig's UDP gateway in software (any model file)"),
        "proxy": ("trms_sim.udp_proxy", "main", "drop, delay and reorder datagrams between the bridge and the gateway"),
    },
    "compare": ("trms_bringup.studies.compare", "main", "one experiment in MIL and on the rig (HIL) side by side, what the "
                "simulation got wrong, and optionally the retune on the rig"),
    "faults": ("trms_bringup.studies.faults", "main", "the fault study: link loss, delay, reordering, killed processes"),
    "thesis": {
        "table": ("trms_control.thesis_table", "main", "the thesis's IOPID tables beside what their gains give"),
        "figures": ("trms_sim.figures", "main", "the thesis's open-loop figures 2.3-2.8 as PNG"),
    },
}


def _line(verb: str, entry: tuple[str, str, str]) -> str:
    return f"  {verb:20s} {entry[2]}"


def usage() -> str:
    """What ``trms --help`` prints: every verb with one line."""
    lines = ["usage: trms VERB [ARGS ...]   (trms VERB --help for a verb's options)", "", "verbs:"]
    for verb, entry in VERBS.items():
        if isinstance(entry, dict):
            for sub, e in entry.items():
                lines.append(_line(f"{verb} {sub}".strip(), e))
        else:
            lines.append(_line(verb, entry))
    lines += ["", "docs/commands.md has every verb with an example; the old trms-* names are aliases for one release."]
    return "\n".join(lines)


def resolve(argv: list[str]) -> tuple[Callable[..., int], list[str], str]:
    """The function a command line runs, the arguments it gets and its name (``trms tune study``)."""
    verb, rest = argv[0], argv[1:]
    entry = VERBS.get(verb)
    if entry is None:
        raise KeyError(verb)
    prog = f"trms {verb}"
    if isinstance(entry, dict):
        if rest and rest[0] in entry and rest[0]:
            prog += f" {rest[0]}"
            entry, rest = entry[rest[0]], rest[1:]
        elif "" in entry:
            entry = entry[""]
        else:
            raise KeyError(f"{verb} {rest[0] if rest else ''}".strip())
    module, name, _help = entry
    return getattr(importlib.import_module(module), name), rest, prog


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``trms``."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(usage())
        return 0 if argv else 2
    try:
        fn, rest, prog = resolve(argv)
    except KeyError as exc:
        subs = VERBS.get(argv[0])
        known = ", ".join(k for k in subs if k) if isinstance(subs, dict) else ", ".join(VERBS)
        print(f"trms: unknown verb {exc.args[0]!r}; one of: {known} (trms --help)", file=sys.stderr)
        return 2
    return int(fn(rest, prog=prog) or 0)


if __name__ == "__main__":
    raise SystemExit(main())
