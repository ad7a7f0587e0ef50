#!/usr/bin/env bash
# YARP's Python bindings, built once from the yarp-middleware source distribution on PyPI into a
# wheel cache, then installed into PYTHON's environment (YARP publishes no wheel for Python 3.11).
#
#   scripts/install-yarp-bindings.sh PYTHON CACHE_DIR        (make test-yarp runs it)
#
# Needs Debian's swig and libace-dev (the script installs them when run as root); the build takes
# 10-30 minutes on 2 cores, once per cache. The wheel links no YARP device plugin into its
# Python module: ports and bottles work, `remotecontrolboardremapper` does not (docs/runtime.md).
set -euo pipefail
PYTHON=${1:?usage: $0 PYTHON CACHE_DIR}
CACHE=${2:?usage: $0 PYTHON CACHE_DIR}
VERSION=3.5.0
TAG=$("$PYTHON" -c 'import sys; print(f"cp{sys.version_info[0]}{sys.version_info[1]}")')
mkdir -p "$CACHE"
find_wheel() { ls "$CACHE"/yarp_middleware-"$VERSION"-"$TAG"-*.whl 2>/dev/null | head -n 1 || true; }
WHEEL=$(find_wheel)
if [ -z "$WHEEL" ]; then
  NEED=()
  command -v swig > /dev/null || NEED+=(swig)
  dpkg -s libace-dev > /dev/null 2>&1 || NEED+=(libace-dev)
  if [ ${#NEED[@]} -gt 0 ]; then
    if [ "$(id -u)" -ne 0 ] || ! command -v apt-get > /dev/null; then
      echo "YARP's build needs the Debian packages ${NEED[*]}: run 'sudo apt-get install ${NEED[*]}' and again" >&2
      exit 2
    fi
    export DEBIAN_FRONTEND=noninteractive
    apt-get install -y -q "${NEED[@]}" || { apt-get update -q && apt-get install -y -q "${NEED[@]}"; }
  fi
  echo "building YARP $VERSION's Python bindings into $CACHE (once)"
  # YARP 3.5's sources predate CMake 4 and GCC 12's header clean-up
  CMAKE_POLICY_VERSION_MINIMUM=3.5 CMAKE_BUILD_PARALLEL_LEVEL=$(nproc) \
  CXXFLAGS="-include utility -include cstdint -include limits -include iterator -include algorithm -include functional -include memory -include string -include stdexcept" \
    "$PYTHON" -m pip wheel -q --no-deps -w "$CACHE" "yarp-middleware==$VERSION"
  WHEEL=$(find_wheel)
fi
"$PYTHON" -m pip install -q --no-deps "$WHEEL"
"$PYTHON" -c "import yarp; print('yarp bindings:', yarp.__file__)"
