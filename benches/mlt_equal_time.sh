#!/usr/bin/env bash
# Equal-time comparison of volpath, bdpt and the Metropolis renderers (issues 6, 7):
# benches/equal_time.sh with that list (see its header), then the acceptance per mutation.
# `mlt` runs with its default mutations, and once with only the bidirectional mutation (the
# other five switched off with their integrator parameters; camera walks stay on, as they are
# not a mutation but the estimator of the paths only s = 0 builds), reported as mlt-bidir-only.
# Each Metropolis integrator also runs with `two_stage` (`<name>-2stage`: a BDPT first stage's
# per-pixel brightness divides the chains' target; see README.md, "Two-stage MLT").
two="pssmlt-2stage=pssmlt:two_stage=true,mmlt-2stage=mmlt:two_stage=true,mlt-2stage=mlt:two_stage=true"
only_bidir="mlt-bidir-only=mlt:lens_perturbation=false:caustic_perturbation=false:multi_chain_perturbation=false:medium_perturbation=false:lens_subpath_mutation=false"
exec "$(dirname "$0")/equal_time.sh" --integrators "volpath,bdpt,pssmlt,mmlt,mlt,$only_bidir,$two" "$@"
