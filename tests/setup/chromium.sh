#!/usr/bin/env bash
# nextest setup script `chromium` (.config/nextest.toml): finds Chromium, or installs Debian's package when run as
# root, for the report's test, which opens the page in headless Chromium. Exports the binary to that test as
# TWINPLAN_TEST_CHROMIUM.
source "$(dirname "$0")/common.sh"

install="apt-get install -y --no-install-recommends chromium"

# A Chromium that starts: a binary on PATH whose libraries are missing would fail deep in the test instead.
works() { [ -n "$1" ] && "$1" --version >/dev/null 2>&1; }

find_chromium() {
  local name
  for name in chromium chromium-browser; do
    if works "$(command -v "$name" || true)"; then
      command -v "$name"
      return 0
    fi
  done
  return 1
}

if ! browser=$(find_chromium); then
  if ! command -v apt-get >/dev/null 2>&1; then
    fail "Chromium is missing and this is no Debian system: install Chromium and put \`chromium\` on PATH"
  fi
  if ! is_root; then
    fail "Chromium is missing: install it with \`sudo $install\` (the tests install it themselves only as root)"
  fi
  note "installing Debian's chromium (once; apt's output in $(shown "$env_dir/apt.log"))"
  apt_install chromium || fail "Chromium is missing and apt-get could not install it (no route to Debian's" \
    "packages?): install it with \`$install\` (apt's output in $(shown "$env_dir/apt.log"))"
  browser=$(find_chromium) ||
    fail "Debian's chromium is installed but does not start: see \`chromium --version\`"
fi

export_to_tests TWINPLAN_TEST_CHROMIUM "$browser"
