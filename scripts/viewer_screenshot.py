#!/usr/bin/env python3
"""Screenshot a recording in the real viewers, headless: Rerun (.rrd) or Foxglove Studio (.mcap).

What a person sees on opening the file: the Rerun viewer with the blueprint stored in the .rrd,
or Foxglove Studio 1.48 with the layout written beside the MCAP (``<name>.foxglove.json``).

Usage (from the repository root)::

    python scripts/viewer_screenshot.py rerun runs/compare-.../compare.rrd docs/figures/viewer_rerun.png
    python scripts/viewer_screenshot.py foxglove runs/compare-.../compare.mcap docs/figures/viewer_foxglove.png

Rerun: needs ``Xvfb`` and Mesa's software Vulkan (Debian: ``apt-get install xvfb mesa-vulkan-drivers
libvulkan1 libxkbcommon-x11-0 libgl1-mesa-dri``); it starts a private X server on a free display,
runs ``rerun --screenshot-to`` (the recipe of the project's ecosystem notes, §3) and stops the server.

Foxglove: uses the local, offline Foxglove Studio of the sibling tool directory
``../shared/tools/foxglove-view`` (relative to the repository root; override with
``--tool DIR``), set up once into ``--cache`` (default ``~/.cache/foxglove-view``) with its
``setup.sh``; ports 8765/8766 on 127.0.0.1 are used while it runs.

The PNG is scaled to ``--width`` pixels (default 1600) and stored with a 256-colour palette, which
keeps a viewer screenshot well under 500 kB.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _shrink(src: Path, dst: Path, width: int) -> None:
    from PIL import Image

    im = Image.open(src).convert("RGB")
    if im.width > width:
        im = im.resize((width, round(im.height * width / im.width)), Image.LANCZOS)
    im = im.quantize(colors=256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    tmp = dst.with_name(dst.name + ".partial.png")
    im.save(tmp, optimize=True)
    os.replace(tmp, dst)


def _free_display() -> int:
    for n in range(95, 140):
        if not Path(f"/tmp/.X11-unix/X{n}").exists() and not Path(f"/tmp/.X{n}-lock").exists():
            return n
    raise SystemExit("no free X display number in :95..:139")


def rerun_shot(rrd: Path, out: Path, size: str, timeout: float) -> Path:
    for exe in ("Xvfb", "rerun"):
        if shutil.which(exe) is None:
            raise SystemExit(f"{exe} not found (see the module docstring)")
    w, h = (int(x) for x in size.split("x"))
    disp = _free_display()
    xvfb = subprocess.Popen(["Xvfb", f":{disp}", "-screen", "0", f"{w}x{h}x24", "-nolisten", "tcp"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    raw = out.with_name(out.stem + ".raw.png")
    try:
        time.sleep(1.0)
        with tempfile.TemporaryDirectory() as xdg:
            os.chmod(xdg, 0o700)
            # private data/config dirs: no blueprint remembered from an earlier session of the viewer
            env = dict(os.environ, DISPLAY=f":{disp}", XDG_RUNTIME_DIR=xdg, RERUN_ANALYTICS="0",
                       XDG_DATA_HOME=xdg, XDG_CONFIG_HOME=xdg, XDG_CACHE_HOME=xdg)
            subprocess.run(["rerun", "--hide-welcome-screen", "--window-size", size, "--screenshot-to", str(raw),
                            str(rrd)], env=env, check=True, timeout=timeout,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    finally:
        xvfb.terminate()
        xvfb.wait(10)
    return raw


def foxglove_shot(mcap: Path, out: Path, layout: Path | None, tool: Path, cache: Path, wait: float) -> Path:
    if not (cache / "www" / "index.html").is_file():
        subprocess.run([str(tool / "setup.sh"), str(cache)], check=True)
    prefix = out.with_name(out.stem + ".raw")
    cmd = [str(tool / "view.sh"), str(cache), str(mcap.resolve()), str(prefix)]
    if layout is not None:
        cmd += [str(layout.resolve()), f"{wait:g}"]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    Path(f"{prefix}_0.png").unlink(missing_ok=True)
    Path(f"{prefix}.log").unlink(missing_ok=True)  # the browser console (view.sh): not kept
    return Path(f"{prefix}_1.png")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("viewer", choices=("rerun", "foxglove"))
    ap.add_argument("recording", type=Path, help=".rrd (rerun) or .mcap (foxglove)")
    ap.add_argument("out", type=Path, help="PNG to write")
    ap.add_argument("--width", type=int, default=1600, help="width of the stored PNG [px] (default 1600)")
    ap.add_argument("--size", default="1600x1000", help="Rerun window size (default 1600x1000)")
    ap.add_argument("--layout", type=Path, help="Foxglove layout (default <recording stem>.foxglove.json)")
    ap.add_argument("--wait", type=float, default=40.0, help="Foxglove: seconds to wait before the shot")
    ap.add_argument("--tool", type=Path, default=ROOT / ".." / "shared" / "tools" / "foxglove-view",
                    help="foxglove-view tool directory (default ../shared/tools/foxglove-view)")
    ap.add_argument("--cache", type=Path, default=Path.home() / ".cache" / "foxglove-view",
                    help="where setup.sh installed Foxglove Studio")
    ap.add_argument("--timeout", type=float, default=300.0, help="Rerun: give up after this many seconds")
    args = ap.parse_args(argv)
    if not args.recording.is_file():
        ap.error(f"{args.recording} does not exist")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    if args.viewer == "rerun":
        raw = rerun_shot(args.recording, args.out, args.size, args.timeout)
    else:
        layout = args.layout or args.recording.with_suffix(".foxglove.json")
        raw = foxglove_shot(args.recording, args.out, layout if layout.is_file() else None, args.tool,
                            args.cache, args.wait)
    _shrink(raw, args.out, args.width)
    raw.unlink(missing_ok=True)
    print(f"{args.out}: {args.out.stat().st_size / 1e3:.0f} kB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
