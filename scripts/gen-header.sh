#!/bin/sh
# Regenerates include/talkinghead.h from ffi/src with the cbindgen pinned in Cargo.toml
# (through the test that checks it, so no cbindgen binary is needed).
set -eu
cd "$(dirname "$0")/.."
TALKINGHEAD_WRITE_HEADER=1 cargo test --release -p talkinghead-ffi --test c_abi header_is_current
