"""Throughput and quality measurements behind ``python -m sb3_mavsn.bench``: one module per
measured layer (simulator, mapping, environment, training). They sit above every layer they
measure, so measuring never bends the layer order (docs/architecture.md)."""
