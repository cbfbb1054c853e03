# The default benchmark on 3 episodes per suite (tests, smoke runs); the numbers mean little.
episodes: 3
out: out/benchmark-quick
