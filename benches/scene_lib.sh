# Sourced by equal_time.sh and make_references.sh: the binary they run and a shared scene's
# Mitsuba 3 reference, resolution and scene file.

# Prints $PATHSPACE_BIN, or builds the release binary of the checkout at $1 and prints its path
# (under $CARGO_TARGET_DIR, default target/).
pathspace_bin() {
    local root="$1"
    if [[ -n "${PATHSPACE_BIN:-}" ]]; then
        echo "$PATHSPACE_BIN"
        return
    fi
    (cd "$root" && cargo build --release --quiet) >&2
    echo "${CARGO_TARGET_DIR:-$root/target}/release/pathspace"
}

# Sets ref (the Mitsuba 3 reference EXR), w and h (its resolution) and xml (the scene file)
# for scene folder $2 under the shared folder $1.
shared_scene() {
    local shared="$1" s="$2" size
    ref=$(ls "$shared/references/${s}"_*.exr | grep -v '\.var\.exr$' | head -1)
    size=$(basename "$ref" .exr | sed 's/.*_//')
    w=${size%x*}
    h=${size#*x}
    xml="$shared/scenes/$s/scene.xml"
    [[ -f "$xml" ]] || xml=$(ls "$shared/scenes/$s"/*.xml | head -1)
}
