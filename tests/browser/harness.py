"""Drive the course in a real JupyterLab with Debian's chromium (Playwright, no browser download).

``LabServer`` starts ``jupyter lab`` headless on 127.0.0.1 with a random free port and token,
a clean user-settings folder and a temporary copy of the notebooks. ``run_notebook`` opens one
notebook in a browser page, runs all cells, waits for the kernel to go idle and returns a
``Report`` of what a student would see go wrong: error outputs, stderr, widgets that do not
display, browser console errors and kernel tracebacks (a widget callback that raises is logged
by the kernel, not shown in the notebook). ``move_widget`` moves one control and waits until its
figure redraws and its printed value follows.
"""

from __future__ import annotations

import json
import os
import re
import secrets
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
# Kernel-side failures that never reach the notebook (widget callbacks) land in the server log.
KERNEL_TRACEBACK = re.compile(r"Traceback \(most recent call last\)|Exception in comm_msg")


def find_chromium() -> str | None:
    """Debian's chromium (or ``$IIDA_CHROMIUM``), or None when no browser is installed."""
    for candidate in (os.environ.get("IIDA_CHROMIUM"), shutil.which("chromium"),
                      "/usr/bin/chromium"):
        if candidate and Path(candidate).is_file():
            return candidate
    return None


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# Settings of a fresh student machine, minus what covers screenshots (the news and update
# notifications and the empty space after the last cell), with every cell in the DOM
# (windowing off) so the checks see all outputs. The widget manager saves widget state on save,
# as docs/modes.md tells students to set it, so a reopened notebook shows its controls instead of
# "model not found".
USER_SETTINGS = {
    "@jupyterlab/apputils-extension/notification.jupyterlab-settings":
        {"fetchNews": "false", "checkForUpdates": False},
    "@jupyterlab/notebook-extension/tracker.jupyterlab-settings":
        {"windowingMode": "none", "scrollPastEnd": False},
    "@jupyter-widgets/jupyterlab-manager/plugin.jupyterlab-settings": {"saveState": True},
}


# A widget callback that raises is caught by ipywidgets, which shows the traceback in reply to
# the widget's comm message: JupyterLab has no cell for it, so the student sees nothing happen
# (the comm manager's own log records go to no cell either). This IPython startup file (test
# kernels only) also writes those tracebacks to the kernel process's real stderr, which is the
# server's log, where ``collect`` finds them. Errors of cells stay cell outputs only.
KERNEL_STARTUP = """\
import logging as _logging
import sys as _sys
import traceback as _traceback

_handler = _logging.StreamHandler(_sys.__stderr__)
_handler.setFormatter(_logging.Formatter("[test kernel] %(name)s %(levelname)s: %(message)s"))
_logging.getLogger("Comm").addHandler(_handler)

_ip = get_ipython()
_show = _ip.showtraceback


def _showtraceback(*args, **kwargs):
    try:
        kind = _ip.kernel.get_parent()["header"]["msg_type"]
    except Exception:
        kind = None
    if kind != "execute_request":
        print(f"[test kernel] exception while handling {kind}:", file=_sys.__stderr__)
        _traceback.print_exc(file=_sys.__stderr__)
        _sys.__stderr__.flush()
    return _show(*args, **kwargs)


_ip.showtraceback = _showtraceback
"""


class LabServer:
    """``jupyter lab`` on 127.0.0.1 serving a temporary copy of ``notebooks``."""

    def __init__(self, notebooks: list[Path], env: dict[str, str] | None = None,
                 startup_timeout: float = 90.0):
        self.tmp = Path(tempfile.mkdtemp(prefix="iida-lab-"))
        self.root = self.tmp / "notebooks"
        self.root.mkdir()
        for nb in notebooks:
            shutil.copy(nb, self.root / nb.name)
        settings = self.tmp / "user-settings"
        for rel, value in USER_SETTINGS.items():
            path = settings / rel
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(json.dumps(value))
        startup = self.tmp / "ipython" / "profile_default" / "startup"
        startup.mkdir(parents=True)
        (startup / "00-log-widget-errors.py").write_text(KERNEL_STARTUP)
        self.port, self.token = free_port(), secrets.token_hex(16)
        self.url = f"http://127.0.0.1:{self.port}"
        self.log_path = self.tmp / "server.log"
        full_env = dict(os.environ)
        full_env.pop("MPLBACKEND", None)  # the kernels use the inline backend, as for students
        full_env["PYTHONPATH"] = os.pathsep.join(
            [str(REPO)] + [p for p in full_env.get("PYTHONPATH", "").split(os.pathsep) if p])
        full_env["IPYTHONDIR"] = str(self.tmp / "ipython")
        full_env.update(env or {})
        cmd = [sys.executable, "-m", "jupyterlab", "--no-browser", "--allow-root",
               "--ip=127.0.0.1", f"--port={self.port}", "--ServerApp.port_retries=0",
               f"--IdentityProvider.token={self.token}", f"--ServerApp.root_dir={self.root}",
               "--LabApp.expose_app_in_browser=True", f"--LabApp.user_settings_dir={settings}",
               f"--LabApp.workspaces_dir={self.tmp / 'workspaces'}"]
        self._log = open(self.log_path, "w")  # noqa: SIM115 (closed in close())
        self.proc = subprocess.Popen(cmd, stdout=self._log, stderr=subprocess.STDOUT,
                                     env=full_env, cwd=self.root)
        deadline = time.monotonic() + startup_timeout
        while True:
            if self.proc.poll() is not None:
                raise RuntimeError(f"jupyter lab exited ({self.proc.returncode}):\n"
                                   f"{self.log_text()[-3000:]}")
            try:
                with urllib.request.urlopen(f"{self.url}/api/status?token={self.token}",
                                            timeout=2) as r:
                    if r.status == 200:
                        break
            except OSError:
                pass
            if time.monotonic() > deadline:
                self.close()
                raise RuntimeError(f"jupyter lab did not answer within {startup_timeout} s")
            time.sleep(0.3)

    def log_text(self, start: int = 0) -> str:
        self._log.flush()
        return self.log_path.read_text(errors="replace")[start:]

    def log_size(self) -> int:
        return len(self.log_text())

    def lab_url(self, name: str) -> str:
        # reset: a fresh workspace, so no tab of an earlier notebook is restored beside it
        return f"{self.url}/lab/tree/{name}?reset&token={self.token}"

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(10)
        self._log.close()
        shutil.rmtree(self.tmp, ignore_errors=True)


@dataclass
class Report:
    """What went wrong in one notebook, as a student would see it (empty lists: all good)."""

    notebook: str
    errors: list[str] = field(default_factory=list)       # error and stderr outputs, by cell
    widgets: list[str] = field(default_factory=list)      # "Error displaying widget ..."
    console: list[str] = field(default_factory=list)      # browser console errors
    kernel: list[str] = field(default_factory=list)       # tracebacks in the kernel's log
    seconds: float = 0.0

    @property
    def problems(self) -> list[str]:
        return ([f"output: {e}" for e in self.errors] + [f"widget: {w}" for w in self.widgets]
                + [f"console: {c}" for c in self.console] + [f"kernel: {k}" for k in self.kernel])

    def __str__(self) -> str:
        lines = [f"{self.notebook}: {len(self.problems)} problem(s) in {self.seconds:.0f} s"]
        return "\n  ".join(lines + self.problems)


# --- JavaScript run in the page -----------------------------------------------------------------

CURRENT = "window.jupyterapp && window.jupyterapp.shell.currentWidget"

JS_READY = f"""(name) => {{
  const w = {CURRENT};
  const k = w && w.context && w.context.path.endsWith(name) && w.sessionContext
            && w.sessionContext.session && w.sessionContext.session.kernel;
  return !!k && k.status === 'idle';
}}"""

JS_IDLE = f"""() => {{
  const w = {CURRENT};
  const k = w && w.sessionContext.session && w.sessionContext.session.kernel;
  return !!k && k.status === 'idle'
    && ![...w.node.querySelectorAll('.jp-InputPrompt')].some(p => p.textContent.includes('*'));
}}"""

JS_RUN_ALL = """() => {
  window.__iidaDone = undefined;
  window.jupyterapp.commands.execute('notebook:run-all-cells').then(
    ok => { window.__iidaDone = {ok: ok}; },
    err => { window.__iidaDone = {error: String(err)}; });
}"""

JS_OUTPUT_ERRORS = f"""() => {{
  const w = {CURRENT};
  const found = [];
  const cells = w.content.model.cells;
  for (let i = 0; i < cells.length; i++) {{
    const c = cells.get(i);
    if (c.type !== 'code') continue;
    for (let j = 0; j < c.outputs.length; j++) {{
      const o = c.outputs.get(j).toJSON();
      if (o.output_type === 'error')
        found.push(`cell ${{i}}: ${{o.ename}}: ${{o.evalue}}`.slice(0, 400));
      else if (o.output_type === 'stream' && o.name === 'stderr') {{
        const text = Array.isArray(o.text) ? o.text.join('') : o.text;
        found.push(`cell ${{i}} stderr: ${{text}}`.slice(0, 400));
      }}
    }}
  }}
  // errors rendered inside widgets (an Output widget's traceback) are not in the cell model
  w.content.widgets.forEach((cell, i) => {{
    cell.node.querySelectorAll('.jupyter-widgets [data-mime-type="application/vnd.jupyter.stderr"]')
      .forEach(n => found.push(
        `cell ${{i}} widget output: ...${{n.textContent.trim().slice(-300)}}`));
  }});
  return found;
}}"""

JS_WIDGET_ERRORS = f"""() => {{
  const w = {CURRENT};
  const found = [];
  w.content.widgets.forEach((cell, i) => {{
    cell.node.querySelectorAll('.jp-OutputArea-output').forEach(n => {{
      if (n.textContent.includes('Error displaying widget'))
        found.push(`cell ${{i}}: ${{n.textContent.trim().slice(0, 200)}}`);
    }});
  }});
  return found;
}}"""

JS_HEIGHT = f"""() => {{
  window.jupyterapp.shell.collapseLeft();  // the notebook column as wide as the window allows
  const w = {CURRENT};
  const scroller = w.content.node.querySelector('.jp-WindowedPanel-outer') || w.content.node;
  scroller.scrollTop = 0;
  return scroller.scrollHeight + (window.innerHeight - scroller.clientHeight);
}}"""


def wait_idle(page, timeout_s: float) -> None:
    """Wait until the kernel is idle and no cell shows ``[*]`` (queued or running)."""
    page.wait_for_function(JS_IDLE, timeout=timeout_s * 1000, polling=250)


def open_notebook(page, server: LabServer, name: str, timeout_s: float = 120.0) -> None:
    page.goto(server.lab_url(name))
    page.wait_for_function(JS_READY, arg=name, timeout=timeout_s * 1000, polling=250)


def run_notebook(page, server: LabServer, name: str, console: list[str],
                 timeout_s: float = 900.0) -> Report:
    """Open ``name``, run all cells, wait for idle; return what went wrong.

    ``console`` is the list the page's console handler appends errors to; the messages that
    arrive while this notebook runs are its own.
    """
    t0 = time.monotonic()
    log_start, console_start = server.log_size(), len(console)
    open_notebook(page, server, name)
    page.evaluate(JS_RUN_ALL)
    page.wait_for_function("() => window.__iidaDone !== undefined", timeout=timeout_s * 1000,
                           polling=500)
    wait_idle(page, 120)
    report = collect(page, server, name, console, log_start, console_start)
    report.seconds = time.monotonic() - t0
    return report


def collect(page, server: LabServer, name: str, console: list[str], log_start: int,
            console_start: int) -> Report:
    report = Report(name)
    report.errors = page.evaluate(JS_OUTPUT_ERRORS)
    report.widgets = page.evaluate(JS_WIDGET_ERRORS)
    report.console = console[console_start:]
    log = server.log_text(log_start)
    for m in KERNEL_TRACEBACK.finditer(log):
        report.kernel.append(_traceback_at(log, m.start()))
    return report


def _traceback_at(log: str, start: int) -> str:
    """The traceback starting at ``start``: its first line, then its last frame and the
    exception line (the first unindented line after the frames)."""
    lines = log[start:].splitlines()
    for k, line in enumerate(lines[1:], 1):
        if line and not line[0].isspace() and not line.startswith("Traceback"):
            return "\n".join([lines[0], *lines[max(1, k - 2):k + 1]])
    return "\n".join(lines[:12])


def save_and_reopen(page, server: LabServer, name: str, console: list[str]) -> Report:
    """Save, close the notebook, shut its kernel down, open it again: what does it show?"""
    log_start, console_start = server.log_size(), len(console)
    page.evaluate("() => window.jupyterapp.commands.execute('docmanager:save')")
    page.wait_for_function(f"() => !({CURRENT}).context.model.dirty", timeout=30_000)
    page.evaluate(f"() => ({CURRENT}).sessionContext.shutdown()")
    page.evaluate("() => window.jupyterapp.commands.execute('application:close-all')")
    page.goto("about:blank")
    open_notebook(page, server, name)
    # the widget manager restores saved state after the notebook renders: give it its signal
    page.wait_for_function(f"""() => {{
      const w = {CURRENT};
      return [...w.node.querySelectorAll('.jp-OutputArea-output')]
        .every(n => !n.textContent.includes('Loading widget...'));
    }}""", timeout=60_000, polling=250)
    return collect(page, server, name, console, log_start, console_start)


def screenshot(page, path: Path, width: int = 1280, max_height: int = 16000) -> None:
    """The whole notebook in one PNG: the window grows to the notebook's height (up to
    ``max_height``), scrolled to the top, the file browser collapsed."""
    height = int(page.evaluate(JS_HEIGHT))
    page.set_viewport_size({"width": width, "height": min(max(height, 900), max_height)})
    page.wait_for_timeout(500)  # one layout pass at the new size
    height = int(page.evaluate(JS_HEIGHT))  # cells reflow at the new size
    page.set_viewport_size({"width": width, "height": min(max(height, 900), max_height)})
    page.wait_for_timeout(500)
    path.parent.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(path))
    page.set_viewport_size({"width": width, "height": 900})


# --- widgets -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Move:
    """Move the control labelled ``label``: press ``keys`` on a slider, or pick ``option`` of a
    dropdown. Then its cell's figure must redraw and its printed text show the new value."""

    label: str
    keys: tuple[str, ...] = ()
    option: int | None = None


JS_CELL_STATE = f"""(label) => {{
  const w = {CURRENT};
  for (const [i, cell] of w.content.widgets.entries()) {{
    const labels = [...cell.node.querySelectorAll('.widget-label')]
      .filter(l => l.textContent.trim() === label);
    if (!labels.length) continue;
    const ctl = labels[0].closest('.widget-inline-hbox') || labels[0].parentElement;
    // mark the control for the Python side (other notebooks may be in the DOM too)
    document.querySelectorAll('[data-iida-target]')
      .forEach(n => n.removeAttribute('data-iida-target'));
    ctl.setAttribute('data-iida-target', label);
    const readout = ctl.querySelector('.widget-readout');
    const select = ctl.querySelector('select');
    const value = readout ? (readout.value !== undefined && readout.value !== ''
                             ? readout.value : readout.textContent)
                          : select ? select.options[select.selectedIndex].text : null;
    const imgs = [...cell.node.querySelectorAll('.jp-OutputArea-output img')]
      .filter(im => im.offsetParent !== null);
    const text = [...cell.node.querySelectorAll(
        '.jp-OutputArea-output[data-mime-type="text/plain"] pre')]
      .map(p => p.textContent).join('\\n');
    const readoutFits = readout ? readout.scrollWidth <= readout.clientWidth + 1 : true;
    const labelFits = labels[0].scrollWidth <= labels[0].clientWidth + 1;
    return {{cell: i, value: value && value.trim(), srcs: imgs.map(im => im.src.slice(-200)),
             n_images: imgs.length, text: text, readoutFits, labelFits,
             options: select ? select.options.length : null}};
  }}
  return null;
}}"""


def widget_state(page, label: str) -> dict:
    state = page.evaluate(JS_CELL_STATE, label)
    if state is None:
        raise AssertionError(f"no widget labelled {label!r} in the notebook")
    return state


def move_widget(page, move: Move, timeout_s: float = 60.0) -> tuple[dict, dict, float]:
    """Move one control; wait (no fixed sleep) until the cell's image source changes and the
    printed text contains the control's new value. Returns (before, after, seconds)."""
    before = widget_state(page, move.label)
    box = page.locator("[data-iida-target]")  # marked by widget_state
    t0 = time.monotonic()
    if move.option is not None:
        select = box.locator("select")
        select.select_option(index=move.option)
    else:
        handle = box.locator(".noUi-handle").first
        handle.focus()
        for key in move.keys:
            handle.press(key)
    page.wait_for_function(f"""([label, old]) => {{
      const s = ({JS_CELL_STATE})(label);
      return s && s.value !== old.value && s.srcs.length > 0
        && s.srcs.every(src => !old.srcs.includes(src)) && s.text.includes(s.value);
    }}""", arg=[move.label, before], timeout=timeout_s * 1000, polling=100)
    seconds = time.monotonic() - t0
    return before, widget_state(page, move.label), seconds
