"""Debian Chromium for the browser tests: its path and flags, and Playwright's async API on a
thread of its own.

The wizard's tests hold Playwright's sync API for the whole test session; a second sync instance
in the same thread cannot start. An async instance on its own thread and event loop can, so these
pages are driven with ``run_page(scenario)``, ``scenario(page, js_errors)`` being a coroutine.
"""

from __future__ import annotations

import asyncio
import shutil
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

#: Debian's Chromium and the flags every browser test launches it with.
CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


def run_page(scenario, timeout_s: float = 120.0):
    """Run ``await scenario(page, js_errors)`` in a fresh headless Chromium; skip without one."""
    if not CHROMIUM.exists():
        pytest.skip(f"Debian chromium is not installed at {CHROMIUM} (apt install chromium)")
    api = pytest.importorskip("playwright.async_api")

    async def main():
        profile = tempfile.mkdtemp(prefix="accessibot-chromium-")
        try:
            async with api.async_playwright() as pw:
                try:
                    ctx = await pw.chromium.launch_persistent_context(
                        profile,
                        executable_path=str(CHROMIUM),
                        headless=True,
                        args=CHROMIUM_ARGS,
                        viewport={"width": 1300, "height": 900},
                        bypass_csp=True,
                    )
                except Exception as exc:
                    return ("skip", str(exc).splitlines()[0])
                try:
                    page = await ctx.new_page()
                    errors: list[str] = []
                    page.on("pageerror", lambda e: errors.append(str(e)))
                    return ("ok", await scenario(page, errors))
                finally:
                    await ctx.close()
        finally:
            shutil.rmtree(profile, ignore_errors=True)

    with ThreadPoolExecutor(1) as pool:
        status, value = pool.submit(asyncio.run, main()).result(timeout_s)
    if status == "skip":
        pytest.skip(f"chromium cannot start here: {value}")
    return value
