#!/usr/bin/env bash
# Equal-time comparison of volpath and bdpt (issue 5): benches/equal_time.sh with that list
# (see its header; the ratio column is relMSE / relMSE(volpath), < 1: bdpt ahead).
exec "$(dirname "$0")/equal_time.sh" --integrators volpath,bdpt "$@"
