#!/usr/bin/env bash
# Print the path of a Python >= 3.12 interpreter, or explain and fail.
# Order: python3.12 / python3.13 on PATH (pyenv shims included), then pyenv's installed versions.
set -u
ok() { "$1" -c 'import sys; sys.exit(0 if sys.version_info >= (3, 12) else 1)' >/dev/null 2>&1; }
for cand in python3.12 python3.13 python3; do
    if command -v "$cand" >/dev/null 2>&1 && ok "$cand"; then
        "$cand" -c 'import sys; print(sys.executable)'; exit 0
    fi
done
# pyenv shims only answer with PYENV_VERSION set: ask pyenv's versions directly.
PYENV_ROOT="${PYENV_ROOT:-$HOME/.pyenv}"
if [ -d "$PYENV_ROOT/versions" ]; then
    for dir in $(ls -1d "$PYENV_ROOT"/versions/3.* 2>/dev/null | sort -V); do
        if [ -x "$dir/bin/python3" ] && ok "$dir/bin/python3"; then
            echo "$dir/bin/python3"; exit 0
        fi
    done
fi
echo "error: no Python >= 3.12 found (tried python3.13, python3.12, python3 on PATH and $PYENV_ROOT/versions)." >&2
echo "Install Python 3.12+ (e.g. 'pyenv install 3.12') and re-run." >&2
exit 1
