"""What a technician and the show's other machines talk to: the status board, the
web page, its HTTP server, routes, actions and API, OSC, and the lockstep of
several runtimes (a leader and its followers)."""
