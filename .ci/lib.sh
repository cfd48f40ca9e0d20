# What .ci/run and .ci/long share (sourced, not run): section timing, the
# system packages and the Rerun SDK's venv. Both run from a fresh clone with
# ../shared beside it.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
root=$(pwd)
export CARGO_TERM_COLOR=never

if [ ! -d ../shared ]; then
  echo "CI: ../shared (the rig's shared data) must sit beside the repository" >&2
  exit 1
fi

# Each section's time, printed as it ends and in a table at the end.
section_names=()
section_times=()
section_name=""
section_start=$SECONDS
end_section() {
  if [ -n "$section_name" ]; then
    section_names+=("$section_name")
    section_times+=($((SECONDS - section_start)))
    printf '==== %d s: %s\n' "$((SECONDS - section_start))" "$section_name"
  fi
}
section() {
  end_section
  section_name="$*"
  section_start=$SECONDS
  printf '\n==== %s ==== (%d s in all so far)\n' "$*" "$SECONDS"
}
# The table of section times and the total; call last.
report_times() {
  end_section
  section_name=""
  printf '\n==== section times (%s) ====\n' "$1"
  for i in "${!section_names[@]}"; do
    printf '%6d s  %s\n' "${section_times[$i]}" "${section_names[$i]}"
  done
  printf '%6d s  in all (%d min %d s)\n' "$SECONDS" $((SECONDS / 60)) $((SECONDS % 60))
}

# The AVR toolchain and simavr, Debian's cargo for the firmware, a font for
# plots, Slurm for the scheduler test.
install_system_packages() {
  local apt_packages=(gcc-avr avr-libc binutils-avr simavr libsimavr-dev libelf-dev rustc-web cargo-web rust-web-src fonts-dejavu-core slurm-wlm munge)
  local missing=() p
  for p in "${apt_packages[@]}"; do
    dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p")
  done
  # The release archive's rustc-web (1.85) predates the avr-none target; the
  # security archive's (1.96) has it. An older one already installed is
  # upgraded. (The list is read whole before grep sees it: grep -q exiting
  # early would close the pipe on rustc and fail the pipeline under pipefail.)
  if [ -x /usr/bin/rustc ] && ! grep -qx avr-none <<< "$(/usr/bin/rustc --print target-list 2>/dev/null || true)"; then
    missing+=(rustc-web cargo-web rust-web-src)
  fi
  if [ ${#missing[@]} -gt 0 ]; then
    echo "installing: ${missing[*]}"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >/dev/null
  else
    echo "all present: ${apt_packages[*]}"
  fi
  cargo --version
  /usr/bin/cargo --version
}

# The Rerun SDK 0.36.3 in a venv: its CLI verifies recordings, its reader
# lets the recording tests look inside them. Sets venv and RERUN_PYTHON.
install_rerun_sdk() {
  mkdir -p target/ci
  venv=$root/target/ci/venv
  if [ ! -x "$venv/bin/rerun" ]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install -q rerun-sdk==0.36.3
  fi
  # The CLI writes its config on first use; keep it out of the home folder.
  export XDG_CONFIG_HOME="$root/target/ci/xdg-config" XDG_DATA_HOME="$root/target/ci/xdg-data"
  "$venv/bin/rerun" analytics disable >/dev/null 2>&1 || true
  export RERUN_PYTHON="$venv/bin/python"
  # Not piped into head: the CLI panics when its stdout closes before it is
  # done writing (a fresh run once failed there with exit 102).
  "$venv/bin/rerun" --version > target/ci/rerun-version.txt
  head -1 target/ci/rerun-version.txt
}
