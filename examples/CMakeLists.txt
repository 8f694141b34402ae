# Builds the C and C++ examples against the installed libtalkinghead (scripts/install-lib.sh
# PREFIX), found through its pkg-config file:
#   PKG_CONFIG_PATH=PREFIX/lib/pkgconfig cmake -S examples -B build/examples
#   cmake --build build/examples
cmake_minimum_required(VERSION 3.16)
project(talkinghead_examples C CXX)

set(CMAKE_C_STANDARD 99)
set(CMAKE_CXX_STANDARD 11)

find_package(PkgConfig REQUIRED)
pkg_check_modules(TALKINGHEAD REQUIRED IMPORTED_TARGET talkinghead)

add_executable(dialogue c/dialogue.c)
target_link_libraries(dialogue PRIVATE PkgConfig::TALKINGHEAD m)

add_executable(params c/params.c)
target_link_libraries(params PRIVATE PkgConfig::TALKINGHEAD)

add_executable(hello cpp/hello.cpp)
target_link_libraries(hello PRIVATE PkgConfig::TALKINGHEAD)
