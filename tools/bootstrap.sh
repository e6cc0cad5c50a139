#!/usr/bin/env bash
# Set-up for a fresh Debian 12 machine, idempotent. Two uses (README "Quick start"):
#   bash tools/bootstrap.sh demo   install what is missing, build Release, run a comparison
#                                  on a shipped volume and print where the results are
#   bash tools/bootstrap.sh test   install what is missing, build, run the whole test suite
# Environment: BUILD_DIR (default build), JOBS (default: number of cores).
set -euo pipefail

mode=${1:-demo}
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$here"
build=${BUILD_DIR:-build}
jobs=${JOBS:-$(nproc)}

packages=(cmake g++ make ccache libopenvdb-dev libboost-iostreams-dev zlib1g-dev libtbb-dev
          libopenexr-dev libimath-dev libboost-program-options-dev libpng-dev
          nlohmann-json3-dev libgtest-dev gnuplot-nox libmimalloc-dev libdeflate-dev pkg-config
          libfreetype-dev fonts-dejavu-core openimageio-tools libopenvdb-tools
          chromium chromium-driver
          python3-dev python3-numpy python3-pytest python3-jsonschema pybind11-dev
          python3-openimageio clang libclang-rt-14-dev
          slurm-wlm munge)

# Install only what is missing (apt-get needs root: use sudo when not root)
missing=()
for p in "${packages[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
    echo "bootstrap: installing ${missing[*]}"
    sudo=""
    [ "$(id -u)" -ne 0 ] && sudo="sudo"
    $sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

case "$mode" in
demo)
    cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DVDBC_BUILD_TESTS=OFF > /dev/null
    cmake --build "$build" -j "$jobs" --target vdb_compare
    out=${OUT_DIR:-out/demo}
    # hipip (the paper's data set): regular ray casting against cell-face ray casting
    "$build/tools/vdb_compare" compare volumes/hipip_ironProt_64x64x64_uint8.nhdr \
        --a regular:step=0.5 --b cellface --view-dir 1,0.6,-0.8 --tf default -o "$out"
    echo "bootstrap: results in $here/$out (compare.exr, metrics.vdb, preview/*.png, summary.json)"
    ;;
test)
    cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DVDBC_BUILD_TESTS=ON > /dev/null
    cmake --build "$build" -j "$jobs"
    ctest --test-dir "$build" --output-on-failure -j "$jobs"
    ;;
*)
    echo "usage: bash tools/bootstrap.sh demo|test" >&2
    exit 2
    ;;
esac
