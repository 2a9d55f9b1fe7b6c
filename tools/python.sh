#!/bin/sh
# The Python interpreters Blender's bpy wheels need, found and checked for the Makefile (a shell
# script: it runs before any Python is known to work).
#
#   sh tools/python.sh find X.Y
#       The first interpreter of Python X.Y that can create a virtual environment, as a full
#       path: pythonX.Y or python3 on PATH, then the newest X.Y.* in pyenv's versions folder
#       (pyenv's shims may not run: "command not found"). Nothing where there is none.
#   sh tools/python.sh check CMD NAME NEED EXAMPLE X.Y...
#       Nothing where CMD, given as NAME=CMD, is Python X.Y (one of those listed) and can create
#       a virtual environment; otherwise one line: what CMD is, what is needed (NEED, e.g.
#       "Blender 5.2.4 and 5.3.1 need Python 3.13") and how to pass one (EXAMPLE).
#   sh tools/python.sh version CMD
#       CMD's Python version, X.Y; nothing where CMD does not run.

set -u

# "venv X.Y EXECUTABLE", or "no-venv X.Y EXECUTABLE" where the interpreter lacks venv or
# ensurepip (Debian's python3 without python3-venv). Nothing where it does not run.
probe() {
    "$1" -c 'import sys
try:
    import venv, ensurepip
    usable = "venv"
except ImportError:
    usable = "no-venv"
print(usable, "%d.%d" % sys.version_info[:2], sys.executable)' 2>/dev/null
}

# pyenv's interpreters of Python X.Y, newest patch first. pyenv itself may be missing or not on
# PATH: its default root holds the same folders.
pyenv_pythons() {
    root=$(pyenv root 2>/dev/null) || root=
    [ -n "$root" ] || root=${PYENV_ROOT:-$HOME/.pyenv}
    for folder in "$root"/versions/"$1".*; do
        [ -x "$folder/bin/python$1" ] && echo "${folder##*.} $folder/bin/python$1"
    done | sort -k1,1nr | cut -d' ' -f2-
}

find_python() {
    for candidate in "python$1" python3 $(pyenv_pythons "$1"); do
        probe "$candidate" | {
            read -r usable version executable && [ "$usable $version" = "venv $1" ] && echo "$executable"
        } && return 0
    done
    return 0
}

check_python() {
    command=$1 name=$2 need=$3 example=$4
    shift 4
    probe "$command" | {
        if ! read -r usable version executable; then
            echo "$name=$command does not run (not found, or not a Python): $need; pass one, e.g. $example"
            exit 0
        fi
        for wanted in "$@"; do
            if [ "$version" = "$wanted" ]; then
                [ "$usable" = venv ] || echo "$command (Python $version) cannot create virtual environments: install its venv module (Debian and Ubuntu: apt install python$version-venv), or pass another, e.g. $example"
                exit 0
            fi
        done
        echo "$command is Python $version: $need; pass one, e.g. $example"
    }
}

usage() {
    echo "usage: sh tools/python.sh find X.Y | check CMD NAME NEED EXAMPLE X.Y... | version CMD" >&2
    exit 2
}

case "${1:-}" in
    find) [ $# -eq 2 ] || usage; find_python "$2" ;;
    check) [ $# -ge 6 ] || usage; shift; check_python "$@" ;;
    version) [ $# -eq 2 ] || usage; probe "$2" | { read -r usable version executable && echo "$version"; } ;;
    *) usage ;;
esac
