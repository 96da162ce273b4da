#!/usr/bin/env python3
"""README's picture: a frame of ``hopper view --model utcs --html`` (the Meshcat page of the
gait, as a newcomer's browser shows it) rendered by headless Chromium (Debian's ``chromium``, its
software WebGL) into ``docs/_static/gait.png``."""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from hopper_pin.cli.command import main as hopper

ROOT = Path(__file__).resolve().parent.parent


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--model", default="utcs")
    p.add_argument("--out", type=Path, default=ROOT / "docs" / "_static" / "gait.png")
    p.add_argument("--size", default="1000,420", help="the window, pixels W,H")
    p.add_argument(
        "--budget", type=int, default=3000, help="virtual milliseconds the page plays before the shot"
    )
    args = p.parse_args(argv)
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        raise SystemExit("needs Debian's chromium (apt-get install chromium)")
    with tempfile.TemporaryDirectory() as tmp:
        page = Path(tmp) / "gait.html"
        if hopper(["view", "--model", args.model, "--html", str(page), "--quiet"]) != 0:
            return 1
        args.out.parent.mkdir(parents=True, exist_ok=True)
        subprocess.run(
            [chromium, "--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
             "--no-first-run", "--disable-background-networking", f"--user-data-dir={tmp}/profile",
             f"--window-size={args.size}", f"--virtual-time-budget={args.budget}", f"--screenshot={args.out}",
             page.as_uri()],
            check=True, capture_output=True,
        )  # fmt: skip
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
