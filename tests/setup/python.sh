#!/usr/bin/env bash
# nextest setup script `python` (.config/nextest.toml): a Python virtual environment under target/ with the packages
# pinned in tests/setup/requirements.txt, for the tests that run Python (the simulator written from docs/wire.md,
# UR's ur_rtde client). Exports its interpreter to them as TWINPLAN_TEST_PYTHON. The system's Python is left as it
# is; a second run finds the environment provisioned and returns at once.
source "$(dirname "$0")/common.sh"

requirements=$root/tests/setup/requirements.txt
venv=$env_dir/python
log=$env_dir/pip.log
pins=$(grep -Ev '^[[:space:]]*(#|$)' "$requirements" | tr '\n' ' ')
pins=${pins% }
by_hand="install them with \`$(shown "$venv")/bin/python -m pip install -r tests/setup/requirements.txt\`"
by_hand+=" (pip's output in $(shown "$log"))"

# The simulator written in Python must speak the Rust side's iceoryx2: the pin here and the lock file agree.
pinned=$(sed -n 's/^iceoryx2==\(.*\)$/\1/p' "$requirements")
locked=$(awk '/^name = "iceoryx2"$/ { getline; gsub(/version = |"/, ""); print; exit }' "$root/Cargo.lock")
[ "$pinned" = "$locked" ] ||
  fail "tests/setup/requirements.txt pins iceoryx2==$pinned, Cargo.lock has $locked: pin the Rust crate's version"

# Whether the environment holds exactly the pinned versions, as the requirements file names them.
provisioned() {
  [ -x "$venv/bin/python" ] && "$venv/bin/python" - "$requirements" >/dev/null 2>&1 <<'PY'
import importlib.metadata as metadata
import sys

for line in open(sys.argv[1]):
    line = line.split("#", 1)[0].strip()
    if line:
        name, version = line.split("==")
        if metadata.version(name) != version:
            sys.exit(1)
PY
}

# Debian's python3 makes virtual environments only with python3-venv (ensurepip); as root we install it.
make_venv() {
  rm -rf "$venv"
  python3 -m venv "$venv" >>"$log" 2>&1 && return
  is_root && command -v apt-get >/dev/null 2>&1 && apt_install python3-venv || return 1
  rm -rf "$venv"
  python3 -m venv "$venv" >>"$log" 2>&1
}

if ! provisioned; then
  command -v python3 >/dev/null 2>&1 ||
    fail "python3 is missing: install it with \`apt-get install -y --no-install-recommends python3 python3-venv\`"
  note "installing $pins into $(shown "$venv") (once; pip's output in $(shown "$log"))"
  : >"$log"
  make_venv ||
    fail "python3 cannot make a virtual environment: \`apt-get install -y python3-venv\` adds it (see $(shown "$log"))"
  # Few retries and a short time-out: without a route to the package index this fails within a minute.
  "$venv/bin/python" -m pip install --disable-pip-version-check --no-input --retries 1 --timeout 20 \
    -r "$requirements" >>"$log" 2>&1 ||
    fail "the Python packages $pins are missing and pip could not install them (no route to the index?): $by_hand"
  provisioned || fail "$(shown "$venv") does not hold $pins after pip ran: $by_hand"
fi

export_to_tests TWINPLAN_TEST_PYTHON "$venv/bin/python"
