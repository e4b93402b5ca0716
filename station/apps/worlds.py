"""The world a command's ``--world``, ``--kilombo`` and ``--preset`` options name (``sim run``,
``swarm-study``): a TOML world file or a kilombo.json imported, under one of the presets."""

from __future__ import annotations

from station.errors import StationError


def base_world(world: str | None, kilombo: str | None, preset: str | None, bots=None):
    """The world of a --world TOML or --kilombo file (or the default), under --preset if
    given; returns it, the file's duration (None if it has none) and the file it came from.
    A kilombo.json runs under Kilombo's rules unless --preset names one of ours; ``bots``
    (--kilombo-bots) is Kilombo's bots file of start poses."""
    from sim_backend.world.config import WorldConfig, load_world_config
    from sim_backend.world.kilombo import load_kilombo
    from sim_backend.world.rules import PRESETS, apply_preset

    if world and kilombo:
        raise StationError("--world and --kilombo both given: choose one")
    if bots and not kilombo:
        raise StationError("--kilombo-bots needs --kilombo (the kilombo.json it goes with)")
    duration, source = None, None
    if world:
        config, source = load_world_config(world), f"world file {world}"
    elif kilombo:
        rules = PRESETS[preset][0] if preset is not None else "kilombo"
        imported = load_kilombo(kilombo, rules=rules, bots=bots)
        config, duration = imported.world, imported.duration_s
        source = f"kilombo file {kilombo}"
    else:
        config = WorldConfig()
    if preset is not None:
        config = apply_preset(config, preset)
    return config, duration, source
