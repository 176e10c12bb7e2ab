#!/usr/bin/env bash
# The vendored egui-wgpu (twin/patches/egui-wgpu) is checked, not trusted:
#   1. cargo really uses it (the workspace's [patch.crates-io] takes effect);
#   2. it is the published egui-wgpu 0.37.0 plus sphere-twin.patch and nothing else: the
#      published crate is fetched by cargo into a scratch project, the patch applied to it,
#      and the trees compared (only cargo's packaging files and the two files this project
#      adds may differ);
#   3. the patch changes something (the published crate without it differs), so the
#      comparison cannot pass vacuously.
#
#   .ci/vendored.sh
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
repo="$(pwd)"
vendored="$repo/twin/patches/egui-wgpu"
version=0.37.0

used="$(cargo tree -i egui-wgpu --depth 0 2>/dev/null | head -n 1)"
case "$used" in
  "egui-wgpu v$version ($vendored)") echo "vendored: cargo uses $vendored" ;;
  *) echo "vendored: cargo does not use the vendored egui-wgpu: '$used'" >&2; exit 1 ;;
esac

work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
mkdir "$work/scratch"
cat >"$work/scratch/Cargo.toml" <<TOML
[package]
name = "fetch-egui-wgpu"
version = "0.0.0"
edition = "2021"
publish = false
[lib]
path = "lib.rs"
[dependencies]
egui-wgpu = { version = "=$version", default-features = false }
TOML
touch "$work/scratch/lib.rs"
(cd "$work/scratch" && cargo fetch -q)
crate="$(ls "${CARGO_HOME:-$HOME/.cargo}"/registry/cache/*/egui-wgpu-$version.crate | head -n 1)"
tar -xzf "$crate" -C "$work"
published="$work/egui-wgpu-$version"
same() {
  diff -r -q -x .cargo_vcs_info.json -x Cargo.lock -x PATCHED.md -x sphere-twin.patch "$1" "$vendored"
}
if same "$published" >/dev/null; then
  echo "vendored: the published crate without the patch equals the vendored tree: the patch changes nothing" >&2
  exit 1
fi
(cd "$published" && patch -p1 -s <"$vendored/sphere-twin.patch")
if ! same "$published"; then
  echo "vendored: $vendored is not egui-wgpu $version plus sphere-twin.patch (the differences above)" >&2
  exit 1
fi
echo "vendored: $vendored is egui-wgpu $version (from crates.io) plus sphere-twin.patch, nothing else"
