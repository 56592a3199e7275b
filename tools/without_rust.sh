#!/usr/bin/env bash
# Runs a command as on a machine without Rust: PATH without the folders that hold cargo or
# rustc, and none of rustup's or cargo's variables.
set -euo pipefail
path=""
IFS=: read -ra dirs <<< "${PATH}"
for dir in "${dirs[@]}"; do
  if [ -n "$dir" ] && [ ! -e "$dir/cargo" ] && [ ! -e "$dir/rustc" ]; then
    path="${path:+$path:}$dir"
  fi
done
exec env -u RUSTUP_HOME -u CARGO_HOME -u RUSTUP_TOOLCHAIN -u CARGO PATH="$path" "$@"
