#!/usr/bin/env bash
# Installs every Debian package hvs needs to build, run the demo and run the tests.
# Idempotent: when everything is present it prints nothing and exits 0.
set -euo pipefail

PACKAGES=(
  build-essential cmake ninja-build pkg-config ccache git
  mesa-vulkan-drivers libvulkan-dev vulkan-validationlayers vulkan-tools
  glslang-tools glslang-dev
  libglm-dev libtinygltf-dev libstb-dev libopencv-dev libeigen3-dev libpcl-dev
  libmeshoptimizer-dev nlohmann-json3-dev libcli11-dev libnanoflann-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  clang libclang-rt-14-dev llvm python3
  libcpp-httplib-dev
  libgrpc++-dev libgrpc-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler grpc-proto
  python3-grpcio python3-protobuf openssl libssl-dev
  nats-server libnats-dev
  chromium fonts-dejavu-core
)

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if ((${#missing[@]})); then
  echo "setup: installing ${#missing[@]} package(s): ${missing[*]}" >&2
  SUDO=""
  if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

# Node.js tools the tests use (the Khronos glTF validator), from the npm registry into .cache/node (not in git).
NODE_PACKAGES=(nodejs npm)
missing=()
for p in "${NODE_PACKAGES[@]}"; do
  if ! command -v "${p/nodejs/node}" >/dev/null 2>&1; then missing+=("$p"); fi
done
if ((${#missing[@]})); then
  echo "setup: installing ${missing[*]}" >&2
  SUDO=""
  if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi
NODE_DIR="$(cd "$(dirname "$0")/.." && pwd)/.cache/node"
# three.js (served by `hvs serve --web` itself, so the page works offline) and puppeteer-core (drives Debian's
# chromium in the browser test; PUPPETEER_SKIP_DOWNLOAD: it must not fetch a browser of its own).
NODE_WANT=(gltf-validator@2.0.0-dev.3.10 three@0.187.0 puppeteer-core@26.1.0)
node_missing=()
for spec in "${NODE_WANT[@]}"; do
  name=${spec%@*}
  version=${spec##*@}
  pkg="$NODE_DIR/node_modules/$name/package.json"
  if [ ! -f "$pkg" ] || ! grep -q "\"version\": \"$version\"" "$pkg"; then node_missing+=("$spec"); fi
done
if ((${#node_missing[@]})); then
  echo "setup: installing ${node_missing[*]} from npm into $NODE_DIR" >&2
  mkdir -p "$NODE_DIR"
  PUPPETEER_SKIP_DOWNLOAD=1 npm install --prefix "$NODE_DIR" --no-audit --no-fund --loglevel=error "${NODE_WANT[@]}" >/dev/null
fi
