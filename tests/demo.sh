#!/bin/sh
# tests/demo.sh - behind `make demo`.
TOP=$(cd "$(dirname "$0")/.." && pwd)
if [ -f "$TOP/tests/demo/run.sh" ]; then
	exec sh "$TOP/tests/demo/run.sh"
fi
echo "mb: the demo material does not exist yet (issue: make-driven reconstructions)."
echo "mb: the tools are built in $TOP/bin; see README.md and man/ for what works today."
