"""The on-page overlay of a replay (HTML file and live viewer): legend, clock, readouts, controls.

Shown top-left over the 3-D view: the title (robot · trajectory · task), the runs left to
right, and per run in its colour the tracking error ‖e‖, the manipulability w and the peak
joint speed max|q̇| reached so far at the current moment; a red "near singular" badge while a
run's w is below :func:`~filtered_ik.viz.singular.singular_threshold` (10 % of the typical w in the
scene). Below: the replay clock (sim time), play/pause, loop, speed and a time slider, so no
one has to open meshcat's own control panel. Keys: space = play/pause, ←/→ = step.

The overlay script owns the replay clock: it seeks meshcat's animation every frame
(``viewer.animator.seek``). ``window.filteredIK`` exposes ``seek(t)``, ``play()``,
``pause()``, ``state()`` and ``ready`` for scripts and tests; ``replay.html#t=12.5`` opens the
replay paused at sim time 12.5 s (used for screenshots).

Safety: the data is embedded as JSON inside ``<script type="application/json">`` with ``<``,
``>``, ``&`` and U+2028/9 escaped, and every text from a log is put into the page with
``textContent`` (never parsed as HTML).
"""

from __future__ import annotations

import html
import json
from typing import Any


def script_json(data: Any) -> str:
    """``json.dumps(data)`` safe inside a ``<script>`` element (no ``</script>``, no ``<!--``)."""
    text = json.dumps(data, ensure_ascii=False, allow_nan=False, separators=(",", ":"))
    for char, esc in (
        ("<", "\\u003c"),
        (">", "\\u003e"),
        ("&", "\\u0026"),
        ("\u2028", "\\u2028"),
        ("\u2029", "\\u2029"),
    ):
        text = text.replace(char, esc)
    return text


_CSS = """
#fik-overlay{position:fixed;left:10px;top:10px;z-index:10;font:13px/1.35 sans-serif;color:#111;
 background:rgba(255,255,255,0.86);box-shadow:0 1px 4px rgba(0,0,0,.3);padding:7px 10px;border-radius:5px;
 max-width:calc(100vw - 40px);user-select:none}
#fik-overlay .fik-title{font-weight:bold}
#fik-overlay .fik-sub{opacity:.85;margin-bottom:4px}
#fik-overlay table{border-collapse:collapse}
#fik-overlay td{padding:1px 6px 1px 0;white-space:nowrap;font-variant-numeric:tabular-nums}
#fik-overlay .fik-swatch{display:inline-block;width:12px;height:12px;margin-right:5px;vertical-align:-1px;
 border:1px solid #333}
#fik-overlay .fik-sing{visibility:hidden;background:#d00;color:#fff;font-weight:bold;padding:0 5px;
 border-radius:3px}
#fik-overlay .fik-sing.on{visibility:visible}
#fik-overlay .fik-clock{font-size:15px;font-weight:bold;margin-top:5px}
#fik-overlay .fik-controls{margin-top:4px}
#fik-overlay button,#fik-overlay select{font:12px sans-serif;margin-right:4px}
#fik-overlay input[type=range]{width:260px;vertical-align:middle}
#fik-overlay .fik-note{opacity:.75;font-size:11px}
#fik-banner{position:fixed;left:50%;bottom:16px;transform:translateX(-50%);z-index:10;display:none;
 font:bold 16px sans-serif;color:#fff;background:rgba(200,0,0,0.85);padding:6px 14px;border-radius:5px}
"""

_JS = r"""
(function () {
  var D = JSON.parse(document.getElementById('filtered-ik-data').textContent);
  var box = document.getElementById('fik-overlay'), banner = document.getElementById('fik-banner');
  function el(tag, cls, text, parent) {
    var e = document.createElement(tag); if (cls) e.className = cls;
    if (text !== undefined) e.textContent = text; if (parent) parent.appendChild(e); return e;
  }
  el('div', 'fik-title', D.title, box);
  el('div', 'fik-sub', D.order, box);
  var table = el('table', '', undefined, box), cells = [];
  D.runs.forEach(function (r) {
    var tr = el('tr', '', undefined, table), td = el('td', '', undefined, tr);
    var sw = el('span', 'fik-swatch', undefined, td); sw.style.background = r.colour;
    el('span', '', r.label, td);
    var c = {e: el('td', '', '', tr), w: el('td', '', '', tr), qd: el('td', '', '', tr)};
    c.sing = el('span', 'fik-sing', 'near singular', el('td', '', undefined, tr));
    [c.e, c.w, c.qd].forEach(function (x) { x.style.color = r.colour; x.style.fontWeight = 'bold'; });
    cells.push(c);
  });
  var clock = el('div', 'fik-clock', '', box);
  var ctl = el('div', 'fik-controls', undefined, box);
  var playBtn = el('button', '', 'pause', ctl);
  var loopLbl = el('label', '', undefined, ctl), loopBox = el('input', '', undefined, loopLbl);
  loopBox.type = 'checkbox'; loopBox.checked = true; el('span', '', ' loop ', loopLbl);
  var speedSel = el('select', '', undefined, ctl);
  [0.1, 0.25, 0.5, 1, 2, 4].forEach(function (s) {
    var o = el('option', '', '×' + s, speedSel); o.value = s; if (s === 1) o.selected = true;
  });
  var slider = el('input', '', undefined, el('div', '', undefined, box));
  slider.type = 'range'; slider.min = 0; slider.max = D.frames - 1; slider.step = 1; slider.value = 0;
  el('div', 'fik-note', D.threshold_text + ' · black: desired path · gold: target · keys: space, ← →', box);

  var duration = (D.frames - 1) / D.fps, s = 0, playing = true, rate = 1, last = null;
  var api = {ready: false, seek: function (t) { playing = false; s = clamp(t / D.speed); apply(); },
    play: function () { playing = true; }, pause: function () { playing = false; },
    state: function () {
      return {time: s * D.speed, frame: frame(), playing: playing, loop: loopBox.checked, rate: rate};
    }};
  window.filteredIK = api;
  function clamp(x) { return Math.max(0, Math.min(duration, x)); }
  function frame() { return Math.max(0, Math.min(D.frames - 1, Math.round(s * D.fps))); }
  function fmt(x) {
    if (x === null || x === undefined) return '–';  // not finite in the log: shown as missing, not 0
    if (x === 0) return '0';
    return Math.abs(x) < 1e-3 || Math.abs(x) >= 1e4 ? x.toExponential(2) : x.toPrecision(3);
  }
  function apply() {
    var a = window.viewer && viewer.animator;
    if (a && a.actions.length) { a.seek(s); }
    var j = frame(), any = [];
    D.runs.forEach(function (r, i) {
      var c = cells[i];
      c.e.textContent = '‖e‖ ' + fmt(r.e[j]) + ' m';
      c.w.textContent = 'w ' + fmt(r.w[j]) + D.w_unit;
      c.qd.textContent = 'peak |q̇| ' + fmt(r.qd[j]) + ' rad/s';
      var on = r.singular[j] === 1; c.sing.className = 'fik-sing' + (on ? ' on' : '');
      if (on) any.push(r.label);
    });
    banner.style.display = any.length ? 'block' : 'none';
    banner.textContent = any.length ? '⚠ near singularity: ' + any.join(', ') : '';
    clock.textContent = 't = ' + D.sim_t[j].toFixed(2) + ' s of ' + D.sim_t[D.frames - 1].toFixed(2) + ' s' +
      (D.speed !== 1 ? ' (×' + D.speed + ')' : '');
    slider.value = j; playBtn.textContent = playing ? 'pause' : 'play';
  }
  playBtn.onclick = function () { if (!playing && s >= duration) s = 0; playing = !playing; apply(); };
  speedSel.onchange = function () { rate = parseFloat(speedSel.value); };
  slider.oninput = function () { playing = false; s = clamp(slider.value / D.fps); apply(); };
  document.addEventListener('keydown', function (ev) {
    if (ev.key === ' ') { playBtn.onclick(); ev.preventDefault(); }
    else if (ev.key === 'ArrowRight' || ev.key === 'ArrowLeft') {
      playing = false; s = clamp(s + (ev.key === 'ArrowRight' ? 1 : -1) / D.fps); apply();
    }
  });
  function setupCamera() {
    var cam = viewer.camera, c = D.camera;
    cam.fov = c.fov; cam.position.set(c.position[0], c.position[1], c.position[2]); cam.updateProjectionMatrix();
    if (viewer.controls) {
      viewer.controls.target.set(c.target[0], c.target[1], c.target[2]); viewer.controls.update();
    }
    viewer.set_dirty();
  }
  function tick(now) {
    var a = window.viewer && viewer.animator;
    if (!api.ready && a && a.actions.length) {
      a.actions.forEach(function (x) { x.play(); });  // active, but the clock is ours
      setupCamera(); api.ready = true;
      var m = /[#&]t=([0-9.]+)/.exec(location.hash);  // page.html#t=12.5 opens paused at 12.5 s
      if (m) api.seek(parseFloat(m[1]));
    }
    if (api.ready) {
      if (last !== null && playing) {
        s += rate * (now - last) / 1000;
        if (s > duration) {
          if (loopBox.checked) { s = duration > 0 ? s % duration : 0; } else { s = duration; playing = false; }
        }
      }
      apply();
    }
    last = now;
    requestAnimationFrame(tick);
  }
  requestAnimationFrame(tick);
})();
"""


def overlay_html(data: dict[str, Any]) -> str:
    """The overlay's markup, data and script, to insert before ``</body>``."""
    return (
        f"<style>{_CSS}</style>"
        '<div id="fik-overlay"></div><div id="fik-banner"></div>'
        f'<script type="application/json" id="filtered-ik-data">{script_json(data)}</script>'
        f"<script>{_JS}</script>"
    )


def page_title(data: dict[str, Any]) -> str:
    """The page's ``<title>`` text, HTML-escaped."""
    return html.escape(f"filtered-ik replay: {data.get('title', '')}")
