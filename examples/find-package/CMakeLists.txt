# A program built against the installed talkinghead through its CMake package
# (scripts/install-lib.sh PREFIX installs PREFIX/lib/cmake/talkinghead):
#   cmake -S examples/find-package -B build/fp -DCMAKE_PREFIX_PATH=PREFIX
#   cmake --build build/fp
# `params` links the shared library, `params_static` the static archive.
cmake_minimum_required(VERSION 3.16)
project(talkinghead_find_package C)

find_package(talkinghead 0.1 REQUIRED)

add_executable(params ../c/params.c)
target_link_libraries(params PRIVATE talkinghead::talkinghead)

add_executable(params_static ../c/params.c)
target_link_libraries(params_static PRIVATE talkinghead::static)
