"""The embedded THOR-style simulator: navigation grid, renderer, multi-agent action semantics."""
