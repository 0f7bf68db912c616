"""Bag transport nodes: the recorder node that writes the graph to MCAP and the player that replays a bag onto a graph."""
