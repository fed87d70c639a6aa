#!/bin/sh
# Print the path of a Python $1 interpreter (e.g. 3.13) for the Makefile: `python$1` on PATH if
# it runs, else one that pyenv installed (its shims run a version only when it is selected).
version="$1"
if command -v "python$version" >/dev/null 2>&1 && "python$version" -c "" >/dev/null 2>&1; then
    command -v "python$version"
    exit 0
fi
for candidate in "${PYENV_ROOT:-$HOME/.pyenv}"/versions/"$version".*/bin/"python$version"; do
    if [ -x "$candidate" ]; then
        echo "$candidate"
        exit 0
    fi
done
echo "find_python.sh: no Python $version (install it, or set PYTHON=...)" >&2
echo "python$version"
exit 1
