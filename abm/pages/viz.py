"""The generic browser page of any scenario, and the settings of its server.

``abm viz <scenario>`` serves a scenario's own ``app.py`` when it ships one, else the page
:mod:`abm.viz_page` builds from the model itself (in memory: nothing is written to disk),
for a registered name or a ``package.module:Class`` alike. This module holds what needs no
browser libraries: the sidebar's inputs read from the model (:mod:`abm.viz_inputs`, whose
names are importable from here too).

The server's settings live here too: how long a closed tab's model is kept
(:data:`CULL_TIMEOUT`), the warning for an address other machines can reach
(:func:`exposure_warning`), and how ``abm viz`` runs the server (:func:`run_server`: a
child it stops with itself, its address printed once it answers).
"""

from __future__ import annotations

import contextlib
import ipaddress
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from typing import Any

from abm.pages.viz_inputs import (  # noqa: F401 (the sidebar's names, importable from here)
    MAX_SLIDER_POSITIONS,
    MIN_STEP,
    SEED,
    SLIDER_POSITIONS,
    label_of,
    numbers_in,
    page_color_of,
    parameter_help,
    parameter_inputs,
    probe_range,
    slider_help,
    slider_position,
    slider_step,
    with_constants,
)

#: How long the server keeps a browser tab's session (its model, its kernel) after the tab's
#: connection dropped without closing (a closed tab is freed at once): long enough to come
#: back from a network blip, short enough that abandoned sessions do not pile up (Solara's
#: default is 24 h: 350 -> 458 MB after 390 connections). ``SOLARA_KERNEL_CULL_TIMEOUT``
#: in the environment overrides it (Solara's own setting, e.g. "30s", "10m", "1h").
CULL_TIMEOUT = "2m"
CULL_TIMEOUT_VARIABLE = "SOLARA_KERNEL_CULL_TIMEOUT"
#: glibc's malloc arenas for the server (``MALLOC_ARENA_MAX``; its default is 8 per core).
#: Each session runs in threads of its own, and the memory of a culled session stays in
#: their arenas: the server grew ~7 MB per tracking page loaded and culled with the default,
#: and stays flat with 2 (tests/viz/test_server.py).
MALLOC_ARENAS = "2"

#: The environment variable naming the scenario of the generic page (abm/pages/viz_app.py).
SCENARIO_VARIABLE = "ABM_VIZ_SCENARIO"


def scenario_page(model_cls: type | str, **options: Any):
    """The generic page of ``model_cls``: see :func:`abm.viz_page.scenario_page` (imported
    on demand: it needs solara and matplotlib, the ``viz`` extra)."""
    from abm.pages.viz_page import scenario_page as page

    return page(model_cls, **options)


def server_settings(environ: dict[str, str]) -> dict[str, str]:
    """The server's environment settings that keep its memory flat: abandoned sessions
    culled after :data:`CULL_TIMEOUT`, and :data:`MALLOC_ARENAS` malloc arenas, each
    unless ``environ`` sets its own."""
    return {
        CULL_TIMEOUT_VARIABLE: environ.get(CULL_TIMEOUT_VARIABLE) or CULL_TIMEOUT,
        "MALLOC_ARENA_MAX": environ.get("MALLOC_ARENA_MAX") or MALLOC_ARENAS,
    }


def is_loopback(host: str) -> bool:
    """Whether every address ``host`` names is this machine's loopback (127.0.0.0/8, ::1,
    and 127.0.0.0/8 written as IPv4-mapped IPv6, ``::ffff:127.0.0.1``): only then can no
    other machine reach a server bound to it."""
    try:
        infos = socket.getaddrinfo(host, None, type=socket.SOCK_STREAM)
    except (socket.gaierror, UnicodeError):
        return False
    addresses = {ipaddress.ip_address(info[4][0].split("%")[0]) for info in infos}
    return bool(addresses) and all(_unmapped(a).is_loopback for a in addresses)


def _unmapped(address: ipaddress.IPv4Address | ipaddress.IPv6Address):
    """An IPv4-mapped IPv6 address (``::ffff:127.0.0.1``, ``::ffff:7f00:1``) as the IPv4
    address it is: a socket bound to it serves that IPv4 address only."""
    mapped = getattr(address, "ipv4_mapped", None)
    return mapped if mapped is not None else address


def exposure_warning(host: str) -> str | None:
    """The line ``abm viz`` prints before serving on an address other machines can reach
    (None for loopback). The page runs models on request and has no login."""
    if is_loopback(host):
        return None
    which = (
        "every network interface of this machine"
        if host in ("0.0.0.0", "::", "")
        else f"{host}, an address other machines can reach"
    )
    return (
        f"abm viz: warning: --host {host} serves the page on {which}; anyone who reaches it "
        "can run models here (no login). Use --host 127.0.0.1 to keep it to this machine."
    )


#: Seconds the server has to stop once ``abm viz`` passed it a signal; then it is killed.
STOP_GRACE = 5.0
#: Seconds between two tries of the server's port while it starts.
POLL_INTERVAL = 0.1
#: The signals ``abm viz`` passes on to the server (Ctrl-C, ``kill``, a closed terminal).
FORWARDED = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def page_address(host: str, port: int) -> str:
    """The page's address as a browser takes it (an IPv6 literal in brackets)."""
    return f"http://[{host}]:{port}/" if ":" in host else f"http://{host}:{port}/"


def _reachable(host: str, port: int) -> bool:
    """Whether a server answers on ``host:port`` (a wildcard address: on loopback)."""
    target = {"0.0.0.0": "127.0.0.1", "::": "::1", "": "127.0.0.1"}.get(host, host)
    try:
        socket.create_connection((target, port), timeout=0.5).close()
    except OSError:
        return False
    return True


def _stop_with_parent(parent: int) -> None:  # pragma: no cover - runs in the child
    """In the server's process before it starts (Linux): the kernel sends it SIGTERM when
    ``abm viz`` dies, even of SIGKILL, which no handler can pass on."""
    import ctypes

    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    if os.getppid() != parent:  # abm viz died before the line above
        os._exit(1)


#: Solara's own line with the address, printed before its server listens: left out.
_SOLARAS_ADDRESS = "Solara server is starting at"


def _pass_on(stream: Any) -> None:
    """Copy the server's output to ours as it comes, but for Solara's early address line;
    keep reading if ours is closed (``abm viz | head``), so the server never blocks."""
    for line in iter(stream.readline, b""):
        if _SOLARAS_ADDRESS.encode() in line:
            continue
        with contextlib.suppress(OSError, ValueError):
            sys.stdout.buffer.write(line)
            sys.stdout.flush()
    stream.close()


def run_server(cmd: list[str], env: dict[str, str], host: str, port: int, announce: str) -> int:
    """Run the server ``cmd`` until it stops and return ``abm viz``'s exit code.

    The server is a child in a process group of its own; Ctrl-C, ``kill`` and a closed
    terminal (:data:`FORWARDED`) reach ``abm viz``, which passes them on to the server's
    whole group and waits for it (killed after :data:`STOP_GRACE` seconds); on Linux the
    server also gets SIGTERM if ``abm viz`` itself is killed. ``announce`` (the address) is
    printed once the port answers, not before (a browser opening it earlier was refused);
    the server's output passes through, but for Solara's own early address line.
    A server that exits before it answers is one line on stderr and exit code 1; one that
    a signal stopped gives 128 + the signal's number, as a shell reports it.
    """
    received: list[int] = []  # the signals passed on
    since: list[float] = []  # when the first came
    server: list[subprocess.Popen] = []

    def forward(signum: int, _frame: Any) -> None:
        received.append(signum)
        since[:] = since or [time.monotonic()]
        if server:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(server[0].pid, signum)

    previous = {sig: signal.signal(sig, forward) for sig in FORWARDED}
    try:
        preexec = None
        if sys.platform.startswith("linux"):
            parent = os.getpid()
            preexec = lambda: _stop_with_parent(parent)  # noqa: E731
        env = {**env, "PYTHONUNBUFFERED": "1"}  # its lines pass on as they come
        proc = subprocess.Popen(
            cmd, env=env, process_group=0, preexec_fn=preexec, stdout=subprocess.PIPE
        )
        server.append(proc)
        relay = threading.Thread(target=_pass_on, args=(proc.stdout,), daemon=True)
        relay.start()
        for signum in received[:1]:  # a signal that came while the server was starting
            os.killpg(proc.pid, signum)
        answered = False
        while proc.poll() is None:
            if not answered and not received and _reachable(host, port):
                answered = True
                print(announce, flush=True)
            if since and time.monotonic() - since[0] > STOP_GRACE:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(proc.pid, signal.SIGKILL)
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.wait(timeout=POLL_INTERVAL if not answered else 1.0)
        relay.join(timeout=1.0)
        if received:
            return 128 + received[0]
        if not answered:
            print(
                f"abm viz: the server stopped before it served {page_address(host, port)} "
                f"(exit code {proc.returncode}; its output is above)",
                file=sys.stderr,
            )
            return 1
        return proc.returncode if proc.returncode >= 0 else 128 - proc.returncode
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        for proc in server:  # abm viz stopped on an error of its own: so does the server
            if proc.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(proc.pid, signal.SIGTERM)
                try:
                    proc.wait(timeout=STOP_GRACE)
                except subprocess.TimeoutExpired:
                    os.killpg(proc.pid, signal.SIGKILL)
                    proc.wait()
