"""Running for weeks: the JSON log, systemd's watchdog, the start-up checks, and the
systemd unit (video-texture.service)."""
