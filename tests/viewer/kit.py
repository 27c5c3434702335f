"""Helpers of the viewer tests: the browser's flags, the page's size, a page with its console."""

from __future__ import annotations

import base64
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: The page's size in the tests (CSS pixels, device pixel ratio 1): the panel (290 pixels at
#: the right) leaves room to drag on the canvas.
VIEWPORT = {"width": 400, "height": 300}
#: The manifest's PSNR in the test bundle (what the information panel must show).
PSNR = 31.25


@dataclass
class Page:
    """A page of the viewer with what its console said."""

    page: Any
    messages: list[tuple[str, str]] = field(default_factory=list)

    def errors(self) -> list[tuple[str, str]]:
        return [m for m in self.messages if m[0] in ("error", "pageerror")]

    def state(self, **s: Any) -> dict[str, Any]:
        return self.page.evaluate("s => window.btfquilt.setState(s)", s)

    def pixels(self) -> np.ndarray:
        """A fresh frame: (H, W, 3) uint8, row 0 on top."""
        r = self.page.evaluate("window.btfquilt.readPixels()")
        a = np.frombuffer(base64.b64decode(r["data"]), np.uint8)
        return a.reshape(r["height"], r["width"], 4)[..., :3].copy()


def wait_until(page: Any, expression: str, timeout: float = 10.0) -> None:
    """Poll a JavaScript expression until it is true (the page's content security policy
    forbids the string evaluation that Playwright's wait_for_function uses)."""
    end = time.monotonic() + timeout
    while not page.evaluate(expression):
        if time.monotonic() > end:
            raise AssertionError(f"timed out waiting for {expression}")
        time.sleep(0.05)


def open_page(browser, url: str, wait: bool = True) -> Page:
    ctx = browser.new_context(viewport=VIEWPORT, device_scale_factor=1, accept_downloads=True)
    page = ctx.new_page()
    p = Page(page)
    page.on("console", lambda m: p.messages.append((m.type, m.text)))
    page.on("pageerror", lambda e: p.messages.append(("pageerror", str(e))))
    page.goto(url)
    wait_until(page, "window.btfquilt !== undefined")
    if wait:
        page.evaluate("window.btfquilt.ready")
    return p


def drop(page, name: str, data: bytes) -> None:
    """Drop a file on the page as a user does (a DragEvent with a DataTransfer)."""
    page.evaluate(
        """([name, data]) => {
          const dt = new DataTransfer();
          dt.items.add(new File([Uint8Array.from(atob(data), (c) => c.charCodeAt(0))], name));
          const init = {dataTransfer: dt, bubbles: true, cancelable: true};
          window.dispatchEvent(new DragEvent("drop", init));
        }""",
        [name, base64.b64encode(data).decode()],
    )
