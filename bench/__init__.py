"""hierplan benchmarks: ``python -m bench`` runs every ``bench_*`` module; results go to out/bench/."""
