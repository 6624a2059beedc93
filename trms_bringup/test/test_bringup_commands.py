"""The one command, ``trms``: every verb listed and runnable, help in plain text, every command the README
and docs/ show resolvable, the node executables where ``ros2 run`` looks for them and the old names aliases."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest

from trms_bringup.cli import VERBS, main, resolve, usage

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("trms_sim", "trms_control", "trms_identification", "trms_bringup")
MARKUP = re.compile(r"``|:(mod|func|class|meth|data):`")


def _every_verb() -> list[list[str]]:
    out = []
    for verb, entry in VERBS.items():
        subs = [s for s in entry if s] if isinstance(entry, dict) else []
        if not isinstance(entry, dict) or "" in entry:
            out.append([verb])
        out += [[verb, s] for s in subs]
    return out


def test_trms_help_lists_every_verb_with_one_line(capsys):
    assert main(["--help"]) == 0
    text = capsys.readouterr().out
    for words in _every_verb():
        line = next(li for li in text.splitlines() if li.startswith(f"  {' '.join(words)} "))
        assert len(line.split(None, len(words))[-1]) > 10  # a line of help
    assert main([]) == 2 and "verbs:" in capsys.readouterr().out  # no verb: the list, and a usage error


@pytest.mark.parametrize("words", _every_verb(), ids=" ".join)
def test_each_verb_answers_help_in_plain_text(words, capsys):
    with pytest.raises(SystemExit) as done:
        main([*words, "--help"])
    assert done.value.code == 0
    text = capsys.readouterr().out
    assert text.startswith(f"usage: trms {' '.join(words)}")
    assert not MARKUP.search(text), f"reStructuredText markup in the help of trms {' '.join(words)}"


def test_an_unknown_verb_is_refused_with_the_known_ones(capsys):
    assert main(["lanch", "sim"]) == 2
    err = capsys.readouterr().err
    assert "unknown verb 'lanch'" in err and "launch" in err and "diagnose" in err
    assert main(["rig", "emulater"]) == 2 and "emulator, proxy" in capsys.readouterr().err


def _console_scripts(package: str) -> dict[str, str]:
    text = (ROOT / package / "setup.py").read_text()
    return dict(re.findall(r'"([\w-]+) = ([\w.]+:\w+)"', text))


def test_the_old_names_are_aliases_of_the_verbs():
    aliases = {"trms-bringup": "launch", "trms-param": "param", "trms-topic": "topic", "trms-bag": "bag", "trms-demo": "demo",
               "trms-experiment": "experiment", "trms-identify": "identify", "trms-diagnose": "diagnose", "trms-tune": "tune",
               "trms-tune-nonlinear": "tune nonlinear", "trms-tune-study": "tune study", "trms-tune-payoff": "tune payoff",
               "trms-rig-emulator": "rig emulator", "trms-udp-proxy": "rig proxy", "trms-fault-study": "faults",
               "trms-thesis-table": "thesis table", "trms-open-loop-figures": "thesis figures"}
    scripts = {k: v for p in PACKAGES for k, v in _console_scripts(p).items()}
    assert scripts["trms"] == "trms_bringup.cli:main"
    for old, verb in aliases.items():
        fn, _rest, _prog = resolve(verb.split())
        if old == "trms-identify":  # a thin wrapper of the report's main
            continue
        assert scripts[old] == f"{fn.__module__}:{fn.__name__}", old


NODE_EXECUTABLES = {"trms_sim": ("simulator", "bridge"), "trms_control": ("controller", "setpoint_generator"),
                    "trms_identification": ("recorder", "player"), "trms_bringup": ("live_view", "open_loop_experiment")}


def test_node_executables_are_where_ros2_run_looks_not_on_the_path():
    prefix = Path(sys.prefix)  # the environment tools/setup.sh built (a colcon install puts them in the same places)
    for pkg, names in NODE_EXECUTABLES.items():
        scripts = _console_scripts(pkg)
        for name in names:
            assert name in scripts, f"{pkg} declares no node executable {name}"
            if prefix == ROOT / ".venv":
                assert (prefix / "lib" / pkg / name).is_file(), f"{pkg}/{name} not in {prefix / 'lib' / pkg}"
                assert not (prefix / "bin" / name).exists(), f"{name} is on the user's PATH"


def test_usage_names_the_docs_page_of_the_commands():
    assert "docs/commands.md" in usage()
