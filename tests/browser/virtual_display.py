"""A virtual display for chromium pages: ``requestAnimationFrame`` and ``performance.now()``
driven by vsyncs that follow each other as fast as the page paints (the ``fake_vsync`` fixture;
the study lifecycle test plays its 6 s clips on it)."""

from __future__ import annotations

import json

FAKE_VSYNC_JS = """
(() => {
  // A virtual display: each "vsync" advances performance.now() by one refresh period and runs
  // the queued requestAnimationFrame callbacks with that time. Vsyncs follow each other as fast
  // as the page can paint (a real macrotask between them), so a 6 s clip takes well under 6 s.
  const cfg = __CONFIG__;
  const period = 1000 / cfg.hz;
  // a message-channel macrotask: not clamped to 4 ms like nested setTimeout(0)
  const channel = new MessageChannel();
  channel.port1.onmessage = () => vsync();
  const nextTask = () => channel.port2.postMessage(0);
  let now = 1000.0;
  let queue = [];
  let nextId = 1;
  let scheduled = false;
  const state = { ticks: 0, paused: false, log: [], stopAtTick: -1 };
  performance.now = () => now;
  window.requestAnimationFrame = (cb) => {
    const id = nextId++;
    queue.push([id, cb]);
    schedule();
    return id;
  };
  window.cancelAnimationFrame = (id) => { queue = queue.filter((entry) => entry[0] !== id); };
  function schedule() {
    if (!scheduled && !state.paused) { scheduled = true; nextTask(); }
  }
  function vsync() {
    scheduled = false;
    if (state.paused) return;
    state.ticks += 1;
    now += period;
    const stall = cfg.stalls[String(state.ticks)];
    if (stall) now += stall;
    const due = queue;
    queue = [];
    state.log.push(now);
    for (const [, cb] of due) cb(now);
    if (state.ticks === state.stopAtTick) state.paused = true;
    if (queue.length) schedule();
  }
  state.advance = (ms) => { now += ms; };
  state.pause = () => { state.paused = true; };
  state.resume = () => { state.paused = false; if (queue.length) schedule(); };
  window.__vsync = state;
})();
"""


def virtual_display_script(hz: float = 60.0, stalls: dict[int, float] | None = None) -> str:
    """The init script of a ``hz`` Hz virtual display (optional stalls: {tick: extra ms})."""
    cfg = {"hz": hz, "stalls": {str(k): v for k, v in (stalls or {}).items()}}
    return FAKE_VSYNC_JS.replace("__CONFIG__", json.dumps(cfg))
