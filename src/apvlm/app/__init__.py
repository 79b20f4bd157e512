"""Running things: one episode, a sweep, reports and benchmarks. Returns values; prints nothing."""
