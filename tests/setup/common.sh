# Shared by the nextest setup scripts in this folder (sourced, not run).
#
# A setup script that exits non-zero stops the whole test run before any test starts, which is what we want when a
# prerequisite cannot be had: one line on stderr names what is missing and the command that installs it.

set -euo pipefail

root=${NEXTEST_WORKSPACE_ROOT:-$PWD}
# Under the target directory, so that `cargo clean` takes it away with everything else the build made.
env_dir=${CARGO_TARGET_DIR:-$root/target}/test-env
mkdir -p "$env_dir"
# Absolute: the tests run in their package's folder, not here, and a relative CARGO_TARGET_DIR would miss.
env_dir=$(cd "$env_dir" && pwd)

# Paths as a person would type them from the workspace root.
shown() { printf '%s' "${1#"$root"/}"; }

note() { printf 'twinplan tests: %s\n' "$*" >&2; }

fail() {
  note "$*"
  exit 1
}

# Exports KEY=VALUE to the tests this script was run for.
export_to_tests() {
  [ -n "${NEXTEST_ENV:-}" ] ||
    fail "NEXTEST_ENV is not set: this is a setup script of \`cargo nextest run --workspace\`, not to be run alone"
  printf '%s=%s\n' "$1" "$2" >>"$NEXTEST_ENV"
}

is_root() { [ "$(id -u)" = 0 ]; }

# Installs Debian packages quietly, output in $env_dir/apt.log. The package lists are refreshed only when needed:
# when apt knows no candidate for a package (a fresh machine often has no lists), or when the install fails (lists
# so old that the archive no longer holds the files they name). Short network time-outs, so that a machine without
# a route to the archive fails within a minute instead of retrying for many; a dpkg lock held by another apt is
# waited for rather than failed on.
apt_opts=(-o Acquire::Retries=1 -o Acquire::http::Timeout=20 -o Acquire::https::Timeout=20 -o DPkg::Lock::Timeout=300)
apt_update() { apt-get "${apt_opts[@]}" update >>"$env_dir/apt.log" 2>&1; }
apt_get_install() {
  DEBIAN_FRONTEND=noninteractive apt-get "${apt_opts[@]}" install -y --no-install-recommends "$@" \
    >>"$env_dir/apt.log" 2>&1
}
apt_install() {
  local pkg policy
  for pkg in "$@"; do
    # Read whole before matching: under pipefail, `apt-cache ... | grep -q` fails when grep stops reading early.
    policy=$(apt-cache policy "$pkg" 2>/dev/null || true)
    if ! grep -q 'Candidate: [^(]' <<<"$policy"; then
      apt_update && apt_get_install "$@"
      return
    fi
  done
  apt_get_install "$@" || { apt_update && apt_get_install "$@"; }
}
