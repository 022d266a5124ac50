"""Benchmarks reachable as `supsafe bench NAME` (and from scripts under benchmarks/). Each module has
`add_arguments(parser)` and `run(args) -> dict`; figures are medians of several runs."""
