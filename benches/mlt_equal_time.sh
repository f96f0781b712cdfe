#!/usr/bin/env bash
# Equal-time comparison of volpath, bdpt and the Metropolis renderers (issues 6, 7):
# benches/equal_time.sh with that list (see its header). `mlt` runs with its default mutations;
# converge takes integrator names only, so "mlt with only the bidirectional mutation" is not a
# column yet.
exec "$(dirname "$0")/equal_time.sh" --integrators volpath,bdpt,pssmlt,mmlt,mlt "$@"
