"""The Drake side of sdp-drake: station, LeafSystems (policy wrapper, expert, controller), tasks, rollouts."""
