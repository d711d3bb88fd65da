#!/bin/bash
# Hertz vs harmonic jamming point, N = 256, shortened protocol (gamma to 0.2, average >= 0.1),
# paired seeds. Hertz at P_t = 1e-7 (force_tol 1e-11): the overlap of the harmonic P_t = 1e-5.
cd /work/hertz_jamming
B=./softshear-hertz
C=/work/main/examples/jamming.toml
S="--set system.n=256 --set jamming.strain=0.2 --set jamming.average_from=0.1"
$B jamming-point $C $S --set system.seed=2 --set jamming.samples=19 --out n256_hooke_seeds2-20 --samples 0-3 --threads 1
$B jamming-point $C $S --set system.seed=2 --set jamming.samples=19 --set contact.law=hertz --set contact.restitution=0 --set jamming.pressure=1e-7 --set fire.force_tol=1e-11 --out n256_hertz_seeds2-20 --threads 1
