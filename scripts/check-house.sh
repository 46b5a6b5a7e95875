#!/usr/bin/env bash
# The house rules a script can check, in seconds, no build needed (see check-house.py for
# the list). make test runs it before the build; a breach fails the run with the place.
set -euo pipefail
exec python3 "$(dirname "$0")/check-house.py" "$@"
