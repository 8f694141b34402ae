#!/bin/sh
# Builds the C library in release mode and installs it under PREFIX:
#   PREFIX/lib/libtalkinghead.so, PREFIX/lib/libtalkinghead.a,
#   PREFIX/include/talkinghead.h, PREFIX/include/talkinghead.hpp,
#   PREFIX/lib/pkgconfig/talkinghead.pc
# so that `cc app.c $(pkg-config --cflags --libs talkinghead)` works (with
# PKG_CONFIG_PATH=PREFIX/lib/pkgconfig where PREFIX is not a system one).
# TALKINGHEAD_LIB_DIR=DIR installs the libraries already built in DIR instead of building.
set -eu
if [ $# -ne 1 ]; then
  echo "usage: $0 PREFIX" >&2
  exit 2
fi
root=$(cd "$(dirname "$0")/.." && pwd)
mkdir -p "$1"
prefix=$(cd "$1" && pwd)
if [ -n "${TALKINGHEAD_LIB_DIR:-}" ]; then
  libdir_built=$TALKINGHEAD_LIB_DIR
else
  (cd "$root" && cargo build --release -p talkinghead-ffi)
  libdir_built=${CARGO_TARGET_DIR:-$root/target}/release
fi
version=$(sed -n 's/^version = "\(.*\)"/\1/p' "$root/Cargo.toml" | head -n 1)
mkdir -p "$prefix/lib/pkgconfig" "$prefix/include"
install -m 755 "$libdir_built/libtalkinghead_ffi.so" "$prefix/lib/libtalkinghead.so"
install -m 644 "$libdir_built/libtalkinghead_ffi.a" "$prefix/lib/libtalkinghead.a"
install -m 644 "$root/include/talkinghead.h" "$root/include/talkinghead.hpp" "$prefix/include/"
cat > "$prefix/lib/pkgconfig/talkinghead.pc" <<PC
prefix=$prefix
libdir=\${prefix}/lib
includedir=\${prefix}/include

Name: talkinghead
Description: Embeddable talking-head synthesis runtime (articulatory face and tongue, coarticulation, offscreen rendering)
Version: $version
Libs: -L\${libdir} -Wl,-rpath,\${libdir} -ltalkinghead
Libs.private: -lpthread -ldl -lm
Cflags: -I\${includedir}
PC
echo "installed talkinghead $version under $prefix"
