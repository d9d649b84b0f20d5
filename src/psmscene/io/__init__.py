"""Input and output at the edges: TUM sequences, trajectories, label PNGs, PLY, JSON (CONTRACT.md)."""
