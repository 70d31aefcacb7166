"""``ldmsim plugins``: the planners, controllers and vehicle models installed packages
register (entry points), with where they come from and their options."""

from __future__ import annotations

import argparse

from sim.cli.common import Group, add


def register(sub: Group) -> None:
    """``plugins``."""
    p = add(sub, "plugins", "list the installed plugins (entry points) and their options")
    p.set_defaults(func=_plugins)


def _plugins(args: argparse.Namespace) -> int:
    from sim.config import plugins
    from sim.config.errors import PluginError

    found = 0
    for role, group in plugins.GROUPS.items():
        eps = plugins.registered(role)
        print(f"{role}s ({group}): {len(eps) or 'none'}")
        for name, ep in sorted(eps.items()):
            found += 1
            where = f"{ep.dist.name} {ep.dist.version}" if ep.dist is not None else "?"
            print(f"  {name} = {ep.value}  [{where}]")
            try:
                plugin = plugins.resolve(role, name, None, f"entry point {name!r}")
            except PluginError as exc:
                print(f"    cannot be loaded: {exc}")
                continue
            options = plugins.describe(plugin)
            text = ", ".join(f"{k} = {v}" for k, v in options) if options else "none"
            print(f"    options: {text}")
    if not found:
        print("(a package registers one under the groups above; kind = 'python' with "
              "entry = 'module:attribute' needs no registration)")  # fmt: skip
    return 0
