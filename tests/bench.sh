#!/bin/sh
# tests/bench.sh - behind `make bench`: every tests/bench/*.sh, each printing
# speed figures (ours beside a baseline, same run) as "name value" lines.
exec sh "$(dirname "$0")/scripts.sh" bench
