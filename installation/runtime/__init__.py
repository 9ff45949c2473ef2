"""The gallery runtime: ``installation run --config gallery.toml``, the installation that runs
unattended for weeks (config, schedule, status endpoint, logs, supervision and the loop)."""
