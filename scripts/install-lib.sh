#!/bin/sh
# Builds the C library in release mode and installs it under PREFIX:
#   PREFIX/lib/libtalkinghead.so.VERSION (SONAME libtalkinghead.so.ABI, see ffi/build.rs),
#     with the links libtalkinghead.so.ABI and libtalkinghead.so,
#   PREFIX/lib/libtalkinghead.a,
#   PREFIX/include/talkinghead.h, PREFIX/include/talkinghead.hpp,
#   PREFIX/lib/pkgconfig/talkinghead.pc (shared) and talkinghead-static.pc (the archive),
#   PREFIX/lib/cmake/talkinghead/ (find_package(talkinghead): talkinghead::talkinghead and
#     talkinghead::static)
# so that `cc app.c $(pkg-config --cflags --libs talkinghead)` works (with
# PKG_CONFIG_PATH=PREFIX/lib/pkgconfig where PREFIX is not a system one), and
# `cc app.c $(pkg-config --static --cflags --libs talkinghead-static)` links the archive.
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
major=${version%%.*}
rest=${version#*.}
minor=${rest%%.*}
if [ "$major" = 0 ]; then abi=0.$minor; else abi=$major; fi
soname=libtalkinghead.so.$abi
# What the static archive needs besides itself (rustc --print native-static-libs, plus ALSA for
# the audio output).
static_libs="-lasound -lgcc_s -lutil -lrt -lpthread -lm -ldl -lc"
lib=$prefix/lib
mkdir -p "$lib/pkgconfig" "$lib/cmake/talkinghead" "$prefix/include"
install -m 755 "$libdir_built/libtalkinghead_ffi.so" "$lib/libtalkinghead.so.$version"
ln -sf "libtalkinghead.so.$version" "$lib/$soname"
ln -sf "$soname" "$lib/libtalkinghead.so"
install -m 644 "$libdir_built/libtalkinghead_ffi.a" "$lib/libtalkinghead.a"
install -m 644 "$root/include/talkinghead.h" "$root/include/talkinghead.hpp" "$prefix/include/"
cat > "$lib/pkgconfig/talkinghead.pc" <<PC
prefix=$prefix
libdir=\${prefix}/lib
includedir=\${prefix}/include

Name: talkinghead
Description: Embeddable talking-head synthesis runtime (articulatory face and tongue, coarticulation, offscreen rendering)
Version: $version
Libs: -L\${libdir} -Wl,-rpath,\${libdir} -ltalkinghead
Libs.private: $static_libs
Cflags: -I\${includedir}
PC
# pkg-config cannot make \`--static\` pick libtalkinghead.a over the .so beside it (the linker
# prefers the .so for -ltalkinghead): the archive has a package of its own.
cat > "$lib/pkgconfig/talkinghead-static.pc" <<PC
prefix=$prefix
libdir=\${prefix}/lib
includedir=\${prefix}/include

Name: talkinghead-static
Description: talkinghead, linked from the static archive libtalkinghead.a
Version: $version
Libs: \${libdir}/libtalkinghead.a
Libs.private: $static_libs
Cflags: -I\${includedir}
PC
cat > "$lib/cmake/talkinghead/talkingheadConfigVersion.cmake" <<CM
# find_package(talkinghead VERSION) accepts this installation when the ABI matches: the same
# major version (and, while it is 0, the same minor version) and not older than asked for.
set(PACKAGE_VERSION "$version")
if(PACKAGE_FIND_VERSION VERSION_GREATER PACKAGE_VERSION)
  set(PACKAGE_VERSION_COMPATIBLE FALSE)
elseif(NOT PACKAGE_FIND_VERSION_MAJOR STREQUAL "$major")
  set(PACKAGE_VERSION_COMPATIBLE FALSE)
elseif("$major" STREQUAL "0" AND NOT PACKAGE_FIND_VERSION_MINOR STREQUAL "$minor")
  set(PACKAGE_VERSION_COMPATIBLE FALSE)
else()
  set(PACKAGE_VERSION_COMPATIBLE TRUE)
  if(PACKAGE_FIND_VERSION STREQUAL PACKAGE_VERSION)
    set(PACKAGE_VERSION_EXACT TRUE)
  endif()
endif()
CM
cat > "$lib/cmake/talkinghead/talkingheadConfig.cmake" <<'CM'
# talkinghead's CMake package: find_package(talkinghead) gives the imported targets
#   talkinghead::talkinghead  the shared library (libtalkinghead.so)
#   talkinghead::static       the static archive (libtalkinghead.a) with what it links
get_filename_component(_th_prefix "${CMAKE_CURRENT_LIST_DIR}/../../.." ABSOLUTE)
if(NOT TARGET talkinghead::talkinghead)
  add_library(talkinghead::talkinghead SHARED IMPORTED)
  set_target_properties(talkinghead::talkinghead PROPERTIES
    IMPORTED_LOCATION "${_th_prefix}/lib/@SONAME@"
    IMPORTED_SONAME "@SONAME@"
    INTERFACE_INCLUDE_DIRECTORIES "${_th_prefix}/include")
endif()
if(NOT TARGET talkinghead::static)
  add_library(talkinghead::static STATIC IMPORTED)
  set_target_properties(talkinghead::static PROPERTIES
    IMPORTED_LOCATION "${_th_prefix}/lib/libtalkinghead.a"
    INTERFACE_INCLUDE_DIRECTORIES "${_th_prefix}/include"
    INTERFACE_LINK_LIBRARIES "asound;gcc_s;util;rt;pthread;m;dl")
endif()
set(talkinghead_INCLUDE_DIRS "${_th_prefix}/include")
set(talkinghead_LIBRARIES talkinghead::talkinghead)
unset(_th_prefix)
CM
sed -i "s/@SONAME@/$soname/g" "$lib/cmake/talkinghead/talkingheadConfig.cmake"
echo "installed talkinghead $version ($soname) under $prefix"
