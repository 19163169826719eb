"""Discoverability of the command line: every flag says what it does, `--version`, examples."""

from __future__ import annotations

import argparse
import subprocess
import sys

from tosmnav.cli import build_parser


def _subparsers(ap: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for a in ap._actions:
        if isinstance(a, argparse._SubParsersAction):
            return dict(a.choices)
    return {}


def test_every_flag_of_every_command_has_help() -> None:
    missing = []
    for name, p in _subparsers(build_parser()).items():
        for a in p._actions:
            if isinstance(a, argparse._HelpAction):
                continue
            if not (a.help or "").strip():
                missing.append(f"{name} {'/'.join(a.option_strings) or a.dest}")
    assert not missing, "flags without help: " + ", ".join(missing)


def test_every_command_has_a_one_line_help() -> None:
    ap = build_parser()
    sub = next(a for a in ap._actions if isinstance(a, argparse._SubParsersAction))
    helped = {c.dest for c in sub._choices_actions if c.help}
    assert helped == set(sub.choices), set(sub.choices) - helped


def test_version_and_examples() -> None:
    out = subprocess.run([sys.executable, "-m", "tosmnav", "--version"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and out.stdout.startswith("tosmnav "), out
    assert out.stdout.split()[1][0].isdigit() or "not installed" in out.stdout
    text = build_parser().format_help()
    assert "examples:" in text and "tosmnav plan --robot kirobot1" in text
    assert "tosmnav robots" in text and "tosmnav places --robot" in text
