#!/usr/bin/env bash
# Installs the Debian packages (and the npm glTF validator) that talkinghead needs, only when missing.
# Safe to run repeatedly; called by the README's commands and by .ci/run.
set -euo pipefail

PKGS=(
  mesa-vulkan-drivers  # software Vulkan (lavapipe) for rendering without a GPU
  libvulkan1           # the Vulkan loader
  libasound2-dev       # cpal's ALSA backend
  espeak-ng            # TTS, loaded at run time
  libespeak-ng1
  ffmpeg               # optional MP4 muxing
  xz-utils             # decompresses the ICT FaceKit test data
  g++                  # the C ABI tests compile C/C++ programs (with ASan and UBSan)
  valgrind             # ... and run them under valgrind
  pkg-config           # ... and build against the installed library with pkg-config
  cmake                # ... and build the examples with examples/CMakeLists.txt
)

missing=()
for p in "${PKGS[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

SUDO=""
if [ "$(id -u)" -ne 0 ] && command -v sudo >/dev/null 2>&1; then SUDO="sudo"; fi

if [ ${#missing[@]} -gt 0 ]; then
  echo "install-deps: installing ${missing[*]}" >&2
  log="$(mktemp)"
  if ! { $SUDO env DEBIAN_FRONTEND=noninteractive apt-get update -qq &&
         $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}"; } >"$log" 2>&1; then
    cat "$log" >&2
    echo "install-deps: apt-get failed" >&2
    exit 1
  fi
  rm -f "$log"
fi

# The Khronos glTF validator, used by the model-format tests.
TOOLS_DIR="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)/target/tools"
if [ ! -f "$TOOLS_DIR/node_modules/gltf-validator/package.json" ]; then
  if command -v npm >/dev/null 2>&1; then
    echo "install-deps: installing gltf-validator (npm) into $TOOLS_DIR" >&2
    mkdir -p "$TOOLS_DIR"
    (cd "$TOOLS_DIR" && npm install --silent --no-audit --no-fund gltf-validator@2.0.0-dev.3.10 >&2) || echo "install-deps: gltf-validator install failed" >&2
  else
    echo "install-deps: npm not found; the glTF validator test will fail" >&2
  fi
fi
