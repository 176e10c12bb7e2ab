#!/usr/bin/env bash
# The vendored crates (twin/patches/egui-wgpu, twin/patches/rapier3d-f64) are checked, not
# trusted. For each one:
#   1. cargo really uses it (the workspace's [patch.crates-io] takes effect);
#   2. it is the published crate plus its sphere-twin.patch and nothing else: the published
#      crate is fetched by cargo into a scratch project, the patch applied to it, and the
#      trees compared (only cargo's packaging files and the two files this project adds may
#      differ);
#   3. the patch changes something (the published crate without it differs), so the
#      comparison cannot pass vacuously.
#
#   .ci/vendored.sh
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
repo="$(pwd)"

work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

# check NAME VERSION
check() {
  local name="$1" version="$2"
  local vendored="$repo/twin/patches/$name"
  local used
  used="$(cargo tree -i "$name" --depth 0 2>/dev/null | head -n 1)"
  case "$used" in
    "$name v$version ($vendored)") echo "vendored: cargo uses $vendored" ;;
    *) echo "vendored: cargo does not use the vendored $name: '$used'" >&2; exit 1 ;;
  esac

  local scratch="$work/scratch-$name"
  mkdir "$scratch"
  cat >"$scratch/Cargo.toml" <<TOML
[package]
name = "fetch-$name"
version = "0.0.0"
edition = "2021"
publish = false
[lib]
path = "lib.rs"
[dependencies]
$name = { version = "=$version", default-features = false }
TOML
  touch "$scratch/lib.rs"
  (cd "$scratch" && cargo fetch -q)
  local crate
  crate="$(ls "${CARGO_HOME:-$HOME/.cargo}"/registry/cache/*/"$name-$version.crate" | head -n 1)"
  tar -xzf "$crate" -C "$work"
  local published="$work/$name-$version"
  same() {
    diff -r -q -x .cargo_vcs_info.json -x Cargo.lock -x PATCHED.md -x sphere-twin.patch "$1" "$vendored"
  }
  if same "$published" >/dev/null; then
    echo "vendored: the published $name without the patch equals the vendored tree: the patch changes nothing" >&2
    exit 1
  fi
  (cd "$published" && patch -p1 -s <"$vendored/sphere-twin.patch")
  if ! same "$published"; then
    echo "vendored: $vendored is not $name $version plus sphere-twin.patch (the differences above)" >&2
    exit 1
  fi
  echo "vendored: $vendored is $name $version (from crates.io) plus sphere-twin.patch, nothing else"
}

check egui-wgpu 0.37.0
check rapier3d-f64 0.36.1
