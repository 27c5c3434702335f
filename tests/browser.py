"""Debian's Chromium, headless, as every browser test drives it (PLATFORM-NOTES.md): WebGL2
through ANGLE on the system's GL (Mesa llvmpipe without a GPU), much faster than SwiftShader;
never the browsers `playwright install` would download."""

import os

CHROMIUM = os.environ.get("BTFQUILT_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--use-gl=angle",
    "--use-angle=gl-egl",
    "--ignore-gpu-blocklist",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
