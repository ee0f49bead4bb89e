"""Vehicle-agent processes: each hosts vehicle agents, each vehicle its own agent and state."""
