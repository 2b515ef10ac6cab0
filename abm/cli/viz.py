"""``abm viz``: a scenario's page in the browser, served by ``solara run`` as a child
(the settings of the server in :mod:`abm.pages.viz`)."""

from __future__ import annotations

import argparse
import errno
import os
import shlex
import sys
from pathlib import Path
from typing import Any

from abm.core.errors import UsageError
from abm.core.scenarios import resolve_model


def add_parser(sub: Any) -> None:
    viz = sub.add_parser("viz", help="explore a scenario in the browser (Solara)")
    viz.add_argument("scenario", help="scenario name (see `abm list`) or package.module:Class")
    viz.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1)")
    viz.add_argument("--port", type=int, default=8765, help="port to listen on (default 8765)")
    viz.add_argument(
        "--generic",
        action="store_true",
        help="serve the framework's generic page even where the model ships an app.py "
        "(Mesa's own examples do)",
    )
    viz.add_argument(
        "--dry-run", action="store_true", help="check the address and print the command only"
    )
    viz.set_defaults(func=cmd_viz)


def scenario_app(name: str) -> Path | None:
    """The scenario's own SolaraViz page, ``app.py`` beside its Model's module, or None:
    then ``abm viz`` serves the framework's generic page (abm/pages/viz_page.py) of the model,
    built in memory by the module ``abm.viz_app`` (no file is written)."""
    import importlib.util

    package = resolve_model(name).__module__.rpartition(".")[0]
    spec = importlib.util.find_spec(package) if package else None
    folders = list(spec.submodule_search_locations or []) if spec else []
    for folder in folders:
        app = Path(folder) / "app.py"
        if app.is_file():
            return app
    return None


#: The module ``solara run`` serves for a scenario without an app.py (abm/pages/viz_app.py).
GENERIC_APP = "abm.pages.viz_app"


def viz_command(app: Path | str, host: str, port: int) -> list[str]:
    """The ``solara run`` command line that serves ``app`` (a file or a module) on
    ``host:port``."""
    return [
        *(sys.executable, "-m", "solara", "run", str(app)),
        *("--host", host, "--port", str(port), "--no-open", "--production"),
    ]


def viz_environment() -> dict[str, str]:
    """The environment of ``solara run``: nothing reported, nothing fetched from outside.

    Solara's assets proxy (``/_solara/cdn/...``) fetches any file missing from its cache
    from a public CDN; it is turned off (``SOLARA_ASSETS_PROXY``) and the page's CDN is
    pointed at the files solara-assets installed, served as static assets: an unknown
    file is a 404 at once. Solara's "This website runs on Solara" banner is switched off
    (``SOLARA_THEME_SHOW_BANNER``): it is pinned to the window's bottom right corner, over
    whichever chart scrolls under it.
    """
    import solara.server.settings as settings

    from abm.pages.viz import server_settings

    cache = Path(settings.assets.proxy_cache_dir)  # <venv>/share/solara/cdn
    return {
        **os.environ,
        **server_settings(os.environ),  # abandoned sessions culled (abm.viz.CULL_TIMEOUT)
        "SOLARA_TELEMETRY_MIXPANEL_ENABLE": "False",
        "SOLARA_ASSETS_PROXY": "False",
        "SOLARA_ASSETS_CDN": "/static/assets/cdn/",
        "SOLARA_ASSETS_EXTRA_LOCATIONS": str(cache.parent),
        "SOLARA_THEME_SHOW_BANNER": "False",
    }


def check_address(host: str, port: int) -> None:
    """Refuse an address the server could not listen on (one line, before any URL)."""
    import socket

    if not 0 < port < 65536:
        raise UsageError(f"--port must be between 1 and 65535; got {port}")
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except (socket.gaierror, UnicodeError) as exc:
        raise UsageError(f"--host {host!r} is not an address of this machine: {exc}") from None
    family, kind, proto, _, address = infos[0]
    with socket.socket(family, kind, proto) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind(address)
        except OSError as exc:
            what = "in use" if exc.errno == errno.EADDRINUSE else exc.strerror
            raise UsageError(f"--port {port} on --host {host!r} cannot be used: {what}") from None


def check_generic_page(scenario: str) -> None:
    """Refuse, in one line before any address is printed, a model the generic page cannot
    open: it builds the model with its defaults and the page's seed, as the page does."""
    from abm.core.model import build_model
    from abm.pages.viz import SEED, page_color_of

    model_cls = resolve_model(scenario)
    try:
        model = build_model(model_cls, {}, SEED["value"])
    except Exception as exc:
        raise UsageError(
            f"the generic page opens {scenario} with its defaults and the seed {SEED['value']}, "
            f"which fails: {type(exc).__name__}: {exc} (give every parameter a default)"
        ) from None
    try:
        page_color_of(model)
    except ValueError as exc:
        raise UsageError(f"{model_cls.__name__}.{exc}") from None


def cmd_viz(args: argparse.Namespace) -> int:
    import importlib.util

    from abm.pages.viz import SCENARIO_VARIABLE, exposure_warning, page_address, run_server

    check_address(args.host, args.port)
    if warning := exposure_warning(args.host):
        print(warning, file=sys.stderr)
    app = scenario_app(args.scenario)  # a bad name: one line, before any address is printed
    if args.generic:
        app = None
    for module, package in (("solara", "solara"), ("solara_assets", "solara-assets")):
        if importlib.util.find_spec(module) is None:
            raise UsageError(f"abm viz needs {package}: pip install -e '.[viz]'")
    cmd, env = viz_command(app or GENERIC_APP, args.host, args.port), viz_environment()
    if app is None:  # the server resolves the name as here (from the same folder)
        check_generic_page(args.scenario)
        env[SCENARIO_VARIABLE] = args.scenario
    if args.dry_run:
        setting = f"{SCENARIO_VARIABLE}={shlex.quote(args.scenario)} " if app is None else ""
        print(setting + " ".join(cmd))
        return 0
    address = page_address(args.host, args.port)
    sys.stdout.flush()
    sys.stderr.flush()
    # the server as a child, stopped with abm viz; its address printed once it answers
    announce = f"abm viz: {args.scenario} at {address} (Ctrl+C stops)"
    return run_server(cmd, env, args.host, args.port, announce)
