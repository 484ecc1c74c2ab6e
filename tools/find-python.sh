#!/usr/bin/env bash
# Print the path of a working Python >= 3.12, or explain what to install.
# Order: python3.13 / python3.12 on PATH (checked by running them: a pyenv shim
# for a version that is not selected exists on PATH but fails), then pyenv's
# installed versions under $(pyenv root)/versions.
set -u
ok() { "$1" -c 'import sys, venv; sys.exit(0 if sys.version_info >= (3, 12) else 1)' >/dev/null 2>&1; }
for cand in python3.13 python3.12 python3; do
  p=$(command -v "$cand" 2>/dev/null) || continue
  if ok "$p"; then echo "$p"; exit 0; fi
done
if command -v pyenv >/dev/null 2>&1; then
  root=$(pyenv root 2>/dev/null)
  for d in $(ls -d "$root"/versions/3.1[2-9]* 2>/dev/null | sort -rV); do
    for exe in "$d/bin/python3" "$d/bin/python"; do
      if [ -x "$exe" ] && ok "$exe"; then echo "$exe"; exit 0; fi
    done
  done
fi
cat >&2 <<'MSG'
fe_frog needs Python >= 3.12 (the dolfinx-solver-real wheel does), and none was found.
Looked for: python3.13, python3.12, python3 on PATH, and $(pyenv root)/versions/3.12+.
Install one of:
  - pyenv:   pyenv install 3.12     (then re-run make)
  - Debian:  apt-get install python3.12 python3.12-venv
  - or set PYTHON=/path/to/python3.12 on the make command line.
MSG
exit 1
