"""Screenshots of the docs site's main pages in headless Chromium, to look at them as a reader
would (issue 33). Builds the site (``mkdocs build``) unless ``--site`` names a built one,
serves it on localhost and saves one PNG per page.

    python scripts/screenshots.py --out out/screenshots
    (Debian: apt-get install chromium)
"""

from __future__ import annotations

import argparse
import functools
import http.server
import os
import shutil
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAGES = {
    "home": "",
    "envs": "envs/",
    "benchmark": "benchmark/",
    "controllers": "controllers/",
    "api": "api/",
    "tutorial_1": "notebooks/01_paper_controllers/",
    "tutorial_3": "notebooks/03_train_ppo/",
}
FLAGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--hide-scrollbars",
]  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="out/screenshots")
    ap.add_argument("--site", default=None, help="a built site (default: build one)")
    ap.add_argument("--size", default="1280,1600", help="window width,height in pixels")
    args = ap.parse_args(argv)
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        raise SystemExit("no chromium on PATH (Debian: apt-get install chromium)")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    site = Path(args.site) if args.site else Path(tempfile.mkdtemp()) / "site"
    if not args.site:
        print("building the site ...", flush=True)
        env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
        subprocess.run([sys.executable, "-m", "mkdocs", "build", "-q", "-d", str(site)],
                       cwd=ROOT, env=env, check=True)  # fmt: skip
    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(site))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    port = server.server_address[1]
    try:
        for k, (name, path) in enumerate(PAGES.items(), 1):
            png = out / f"{name}.png"
            with tempfile.TemporaryDirectory() as profile:
                subprocess.run(
                    [browser, *FLAGS, f"--user-data-dir={profile}", f"--window-size={args.size}",
                     f"--screenshot={png.resolve()}", f"http://127.0.0.1:{port}/{path}"],
                    check=True, capture_output=True, timeout=120,
                )  # fmt: skip
            print(f"[{k}/{len(PAGES)}] {png}", flush=True)
    finally:
        server.shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
