#!/usr/bin/env python3
# abd2.py ROUNDS PHI N1,N2,... name=dem... : interleaved dem bench gas rounds; medians of collisions/s and events/s
import sys, subprocess, statistics, json
R, PHI, NS = int(sys.argv[1]), sys.argv[2], sys.argv[3].split(',')
variants = [a.split('=', 1) for a in sys.argv[4:]]
res = {(n, v): [] for n in NS for v, _ in variants}
for r in range(R):
    for n in NS:
        for name, b in variants:
            out = json.loads(subprocess.run([b, 'bench', '--model', 'walton', '--gas', '--n', n, '--phi', PHI, '--json'], capture_output=True, text=True).stdout)
            res[(n, name)].append((out['collisions_per_s'], out['events_per_s']))
for (n, name), v in res.items():
    c = statistics.median(x[0] for x in v); e = statistics.median(x[1] for x in v)
    print(f"phi={PHI} N={n:>6} {name:>5}: collisions/s {c:.3e} events/s {e:.3e} ns/event {1e9/e:.0f}  [{' '.join(f'{x[0]:.2e}' for x in v)}]")
