#!/usr/bin/env bash
# Builds foxhunt for aarch64-unknown-linux-gnu, the companion computers (Raspberry Pi 4/5, ODROID,
# Jetson: 64-bit Linux), on a Debian 12 (bookworm) x86_64 machine, and runs the binary once under QEMU
# user emulation (`foxhunt --version`) to show it is a working aarch64 executable.
# Usage: scripts/cross-aarch64.sh [--release]
#   no argument: the compile check CI runs, a full build and link of the binary without optimisation
#     or debug info (the fastest build that still proves it compiles and links; not one to fly);
#   --release: the binary to fly (the release profile).
# Prints the binary's path on its last line. The build goes to $CARGO_TARGET_DIR (default: target/).
#
# Why Debian's compiler and not rustup's: rustup's aarch64 standard library comes from a server that
# this project's machines cannot reach. Debian's security suite carries `rustc-web` (a current rustc,
# kept for Firefox and Chromium builds) with a multiarch `libstd-rust-web-dev:arm64` of the same
# version, which is the aarch64 standard library. That rustc builds the whole crate graph (target and
# host build scripts alike); cargo is whichever is on PATH (rustup's, or Debian's `cargo-web`).
set -euo pipefail
cd "$(dirname "$0")/.."

target=aarch64-unknown-linux-gnu
# The check overrides Cargo.toml's dev profile, whose optimised dependencies (there for the Monte Carlo
# tests) make a clean build several times longer and prove nothing more about compiling.
check_profile=(
  --profile dev
  --config 'profile.dev.debug=0'
  --config 'profile.dev.package."*".opt-level=0'
  --config 'profile.dev.package.foxhunt-core.opt-level=0'
  --config 'profile.dev.package.foxhunt-sim.opt-level=0'
)
case "${1:-}" in
  "") profile_args=("${check_profile[@]}") profile_dir=debug ;;
  --release) profile_args=(--release) profile_dir=release ;;
  *)
    echo "scripts/cross-aarch64.sh: unknown argument '$1' (usage: scripts/cross-aarch64.sh [--release])" >&2
    exit 2
    ;;
esac

# The workspace's rust-version (let-chains, edition 2024); an older Debian rustc-web cannot build it.
min_rustc=1.88
debian_rustc=/usr/bin/rustc

die() {
  echo "scripts/cross-aarch64.sh: $*" >&2
  exit 1
}
# True when version $1 is at least $2 (1.96.0 vs 1.88).
at_least() { [ "$(printf '%s\n%s\n' "$2" "$1" | sort -V | head -n1)" = "$2" ]; }

command -v dpkg >/dev/null 2>&1 || die "needs a Debian machine (dpkg, apt); this one has no dpkg"
[ "$(dpkg --print-architecture)" = amd64 ] ||
  die "written for an amd64 (x86_64) Debian host; this one is $(dpkg --print-architecture)"

# --- Debian packages --------------------------------------------------------------------------------
# The target's standard library is a foreign-architecture (arm64) package: dpkg must accept arm64.
# (Its package lists come with the apt-get update below: the arm64 library is missing until then.)
if ! dpkg --print-foreign-architectures | grep -qx arm64; then
  [ "$(id -u)" = 0 ] || die "need root to run: dpkg --add-architecture arm64"
  dpkg --add-architecture arm64
fi
need_apt=()
need_apt+=(rustc-web)                  # rustc >= 1.88 (bookworm-security), /usr/bin/rustc; replaces Debian's rustc
need_apt+=(libstd-rust-web-dev:arm64)  # its aarch64 standard library, the same version (multiarch)
need_apt+=(gcc-aarch64-linux-gnu)      # the linker, and the C compiler for the bundled SQLite (rusqlite)
need_apt+=(libc6-dev-arm64-cross)      # the aarch64 C library to link against
need_apt+=(qemu-user)                  # qemu-aarch64: runs the built binary once, here on x86_64
command -v cargo >/dev/null 2>&1 || need_apt+=(cargo-web)  # no rustup here: Debian's cargo
# Install only what is missing, so a second run (or a machine that has them) skips apt entirely.
missing_apt=()
for pkg in "${need_apt[@]}"; do
  dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || missing_apt+=("$pkg")
done
if [ "${#missing_apt[@]}" -gt 0 ]; then
  [ "$(id -u)" = 0 ] || die "need root to install: ${missing_apt[*]}"
  apt-get update -qq
  # rustc-web and libstd-rust-web-dev:arm64 come from bookworm-security: a machine whose apt sources
  # lack it gets bookworm's 1.85, which the version check below refuses. --no-remove: rustc-web
  # replaces Debian's rustc (1.63), and apt would remove that and its cargo rather than ask.
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends --no-remove "${missing_apt[@]}" ||
    die "apt-get could not install: ${missing_apt[*]} (is bookworm-security in the apt sources? would it remove Debian's rustc or cargo, which rustc-web replaces?)"
fi

# --- the toolchain ----------------------------------------------------------------------------------
[ -x "$debian_rustc" ] || die "$debian_rustc is missing after the install (package rustc-web)"
rustc_version=$("$debian_rustc" --version | awk '{print $2}')
at_least "$rustc_version" "$min_rustc" ||
  die "$debian_rustc is $rustc_version; the workspace needs >= $min_rustc (rustc-web from bookworm-security)"
std_dir=$("$debian_rustc" --print sysroot)/lib/rustlib/$target/lib
compgen -G "$std_dir/libstd-*.rlib" >/dev/null ||
  die "no aarch64 standard library in $std_dir (package libstd-rust-web-dev:arm64)"
cargo_version=$(cargo --version | awk '{print $2}')
at_least "$cargo_version" "$min_rustc" ||
  die "$(command -v cargo) is $cargo_version; edition 2024 needs >= $min_rustc (rustup's, or Debian's cargo-web)"
command -v aarch64-linux-gnu-gcc >/dev/null 2>&1 || die "aarch64-linux-gnu-gcc is missing (gcc-aarch64-linux-gnu)"
command -v qemu-aarch64 >/dev/null 2>&1 || die "qemu-aarch64 is missing (package qemu-user)"

# --- the build --------------------------------------------------------------------------------------
export RUSTC=$debian_rustc
# Linker and C toolchain for the target; the host's build scripts keep the host's cc.
export CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_LINKER=aarch64-linux-gnu-gcc
export CC_aarch64_unknown_linux_gnu=aarch64-linux-gnu-gcc
export AR_aarch64_unknown_linux_gnu=aarch64-linux-gnu-ar
echo "== cargo build --target $target ${profile_args[*]} ($("$RUSTC" --version))"
cargo build --locked --target "$target" "${profile_args[@]}" --bin foxhunt

target_dir=${CARGO_TARGET_DIR:-target}
binary=$target_dir/$target/$profile_dir/foxhunt
[ -x "$binary" ] || die "the build reported success but $binary is not there"
# -L: where qemu finds the aarch64 dynamic loader and libc (libc6-dev-arm64-cross installs them there).
echo "== qemu-aarch64 $binary --version"
qemu-aarch64 -L /usr/aarch64-linux-gnu "$binary" --version ||
  die "$binary does not run under qemu-aarch64"
echo "aarch64 binary: $binary"
